"""The trade-off front in a run's recording: the front plot as it grows, one image per change.

Entity `front` (EncodedImage, PNG from `front_plot.front_png`) on the `candidate` timeline: logged
at candidate k when the front of candidates 0..k differs from that of 0..k-1, once every id up to
k has finished (candidates may finish out of order), so the viewer shows at k the front known
after k candidates, whatever the workers.
"""

import rerun as rr

from .front_plot import front_png
from .journal import Candidate
from .pareto import front

ENTITY = "front"


class FrontLog:
    """Feeds finished candidates in any order; logs the front image at each id where it changed."""

    def __init__(self, rec: rr.RecordingStream, timeline: str, title: str):
        self.rec, self.timeline, self.title = rec, timeline, title
        self._waiting: dict[int, Candidate] = {}
        self._known: list[Candidate] = []  # candidates 0..next-1
        self._members: tuple[int, ...] = ()

    def add(self, candidate: Candidate) -> None:
        self._waiting[candidate.id] = candidate
        while len(self._known) in self._waiting:
            self._known.append(self._waiting.pop(len(self._known)))
            members = tuple(c.id for c in front(self._known))
            if members != self._members:
                self._members = members
                self.rec.set_time(self.timeline, sequence=len(self._known) - 1)
                png = front_png(self._known, f"{self.title}: front after {len(self._known)} candidates")
                self.rec.log(ENTITY, rr.EncodedImage(contents=png, media_type="image/png"))
