"""The layout of the rerun viewer for a recording: what a reviewer sees when the file opens.

The lab in 3D (metres, z up) beside the volume and parameter plots and the text entries
(`best` so far, the `candidate` at the cursor, the `legend`; the `front` plot of a trade-off run). Defaults chosen so the lab, the
cables and the collision map are in view: the force map (a slab under the pulleys that would
cover the rest) starts hidden; its eye icon in the blueprint panel shows it.

Rerun 0.46's blueprint has no field for the time cursor, and a viewer opens a file at the end
of its timeline; so a finished run's recording shows its best candidate once more after the
last one (`Recorder.close`), and its final blueprint names that candidate in the 3D view's title.
"""

import rerun.blueprint as rrb

TIMELINE = "candidate"
HIDDEN_BY_DEFAULT = ("lab/maps/force",)


def review_blueprint(with_parameters: bool, best_id: int | None = None, with_front: bool = False) -> rrb.Blueprint:
    """The blueprint; `best_id` once a run is done; `with_front`: a trade-off run's front plot as a tab."""
    texts = rrb.Tabs(*(rrb.TextDocumentView(origin=entity, name=entity) for entity in ("best", "candidate", "legend")),
                     *([rrb.Spatial2DView(origin="front", name="front: volume against relocation")] if with_front else []))
    plots = [rrb.TimeSeriesView(origin="volumes", name="volumes [m^3]")]
    if with_parameters:
        plots.append(rrb.TimeSeriesView(origin="parameters", name="parameters [m, rad]"))
        plots.append(rrb.TimeSeriesView(origin="relocation", name="relocation effort [m]"))
    title = "lab" if best_id is None else f"lab (opens on the best, candidate {best_id}; step through the candidate timeline)"
    lab = rrb.Spatial3DView(origin="lab", name=title, overrides={entity: rrb.EntityBehavior(visible=False) for entity in HIDDEN_BY_DEFAULT})
    return rrb.Blueprint(
        rrb.Horizontal(lab, rrb.Vertical(*plots, texts), column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=False,
    )
