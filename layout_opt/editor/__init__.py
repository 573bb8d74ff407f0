"""`mss-layout edit`: an interactive layout editor in the browser, served by viser.

`session` holds the layout being edited and evaluates the newest state in a worker thread
(coalescing edits); `probe` explains one D position; `drawing` is the 3D scene (the lab, gizmos,
cables, maps); `panel` the side panel (volumes, status, number fields, probe, save); `app`
wires them to one viser server.
"""

from .app import Editor

__all__ = ["Editor"]
