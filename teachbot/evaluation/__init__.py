"""The paper's experiments, driving teaching and imitation with an oracle."""
