"""Help: the keys of every screen, over whatever screen is showing."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Static

HELP_TEXT = """\
[b]Teaching a relation[/b]
You show a few demos; the robot finds the scenes it knows that look most alike and asks
whether each shows the same relation.  From your answers it decides whether what it knows
is good enough (ε_NN ≥ 77 %) or learns a new metric, then places two new objects.

[b]Queries[/b]          y / a  yes       n / x  no      s / space  skip
                 u / backspace  undo the last answer
                 tab  go to the answers list: ↑ ↓ pick one, y / n change it, esc back
                 enter  decide, once every query is answered
[b]Placement[/b]        p  place   esc  cancel the search   1 / 5 / 0  score good / half / wrong
[b]Anywhere[/b]         ?  this help   q  quit (a session can be resumed)   ctrl+q  quit

[dim]esc, enter or ? closes this help[/]"""


class HelpScreen(ModalScreen[None]):
    """The key reference."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape,enter,question_mark,q", "dismiss", "close")
    ]

    def compose(self) -> ComposeResult:
        with Vertical(id="help"):
            yield Static(HELP_TEXT)
