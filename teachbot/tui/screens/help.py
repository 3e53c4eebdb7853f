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
You show a few demos.  The robot finds the scenes it knows that look most alike and asks, \
for each, whether it shows the same relation.  From your answers it decides whether what \
it knows is good enough (ε_NN ≥ 77%) or learns a new metric; then it places two new \
objects and you score the result.  Every answer is saved as you give it.

[b]Start[/b]      ↑ ↓ enter  demo set   tab  next field   r  resume   v  review
[b]Queries[/b]    y / a  yes   n / x  no   s / space  skip   u / ⌫  undo
           tab  the answers list: ↑ ↓ pick, y / n change, esc back
           enter  decide, once every query is answered
[b]Placement[/b]  p  place   esc  cancel   → ←  browse the poses found
           g  good (1)   h  half right (½)   w  wrong (0)   f  finish without placing
[b]Anywhere[/b]   ?  help   q  quit (resume it later; ctrl+q while typing a name)

[dim]esc, enter or ? closes this help[/]"""


class HelpScreen(ModalScreen[None]):
    """The key reference."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape,enter,question_mark", "dismiss", "close"),
        Binding("q", "app.quit", "quit"),
    ]

    def compose(self) -> ComposeResult:
        with Vertical(id="help"):
            yield Static(HELP_TEXT)
