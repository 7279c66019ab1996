"""Several paths in one project (the bowl's two dancers): [[path]] tables, each [[motion]]
naming its path; the motion stage places each path's movements along it."""

from __future__ import annotations

import numpy as np
import pytest

from fabkernel.project import ProjectError, project_from_dict

EXAMPLE_BOWL = {"repulsion": {}, "bowl": {}, "coping": {}}


def _two_paths(**changes):
    data = {"design": "bowl", **EXAMPLE_BOWL,
            "path": [{"points": [[0, 0], [6000, 0]], "scale": 2.0}, {"points": [[0, 3000], [5000, 3500]]}],
            "motion": [{"file": "sample", "start_s": 1.0, "stop_s": 2.0, "path": 1},
                       {"file": "sample", "start_s": 2.0, "stop_s": 3.0, "path": 1},
                       {"file": "sample", "start_s": 0.5, "stop_s": 1.5, "path": 2}]}
    data.update(changes)
    return data


def test_each_motion_is_placed_on_its_own_path_and_scaled_by_it():
    from fabkernel.designs.stages import motion_stage

    p = project_from_dict(_two_paths())
    assert len(p.paths) == 2 and p.path_spec == p.paths[0] and [len(p.motions_on(k)) for k in (1, 2)] == [2, 1]
    stage = motion_stage(p)
    assert [len(ch.movements) for ch in stage.choreographies] == [2, 1]
    assert stage.choreography is stage.choreographies[0]
    # every movement stands on its own path's stretch: its spine (C7) in plan near that path's line
    for ch, (a, b) in zip(stage.choreographies, ([(0, 0), (6000, 0)], [(0, 3000), (5000, 3500)])):
        a, b = np.array(a, float), np.array(b, float)
        d = (b - a) / np.linalg.norm(b - a)
        for m in ch.movements:
            c7 = m.marker("C7")[:, :2]
            rel = c7 - a
            off = np.abs(d[0] * rel[:, 1] - d[1] * rel[:, 0])
            assert np.nanmedian(off) < 1500.0
    # the first path's movements are enlarged twice: the span of a limb twice the unscaled one's
    q = project_from_dict(_two_paths(path=[{"points": [[0, 0], [6000, 0]]}, {"points": [[0, 3000], [5000, 3500]]}]))
    one = motion_stage(q).choreographies[0].movements[0]
    two = stage.choreographies[0].movements[0]
    h1, h2 = np.ptp(one.marker("LWRA")[:, 2]), np.ptp(two.marker("LWRA")[:, 2])
    assert h2 == pytest.approx(2.0 * h1, rel=1e-6)


@pytest.mark.parametrize("change, match", [
    ({"motion": [{"file": "sample", "path": 3}]}, r"path = 3 names no path: the project has 2"),
    ({"motion": [{"file": "sample", "path": 1}]}, r"\[\[path\]\] #2 carries no movement"),
    ({"path": [{"points": [[0, 0]]}, {"points": [[0, 0], [1, 1]]}]}, r"\[\[path\]\] #1 points needs at least 2"),
    ({"path": [{"points": [[0, 0], [1, 1]], "scale": 9.0}, {"points": [[0, 0], [1, 1]]}]}, r"\[\[path\]\] #1 scale = 9.0 is outside"),
    ({"path": []}, r"\[\[path\]\] is empty"),
])
def test_paths_and_their_motions_are_checked(change, match):
    with pytest.raises(ProjectError, match=match):
        project_from_dict(_two_paths(**change))


def test_the_climber_takes_one_path():
    data = _two_paths()
    for k in EXAMPLE_BOWL:
        data.pop(k)
    data["design"] = "climber"
    with pytest.raises(ProjectError, match="design 'climber' takes 1 path, the project gives 2"):
        project_from_dict(data)


@pytest.mark.parametrize("section, value, match", [
    ("bowl", {"radius_mm": 900.0}, r"radius_mm = 900.0 is outside 1000-3000 mm \(BS EN 14974"),
    ("bowl", {"edge_round_mm": 2.0}, r"edge_round_mm = 2.0 is outside 3-100"),
    ("coping", {"forward_mm": 14.0}, r"forward_mm = 14.0 is outside 3-12"),
    ("coping", {"upward_mm": 31.0}, r"upward_mm = 31.0 is outside 3-30"),
    ("coping", {"section": "33.7x4.0"}, r"at least 40 mm"),
    ("coping", {"section": "60x4"}, r"not in EN 10219 table"),
    ("coping", {"stock_length_mm": 7000.0}, r"stock lengths"),
    ("repulsion", {"law": "square"}, r"law = 'square' must be one of step, cosine, gaussian"),
    ("repulsion", {"slice_mm": 1600.0}, r"slice_mm = 1600 must be less than depth_mm = 1500"),
    ("repulsion", {"markers": "  "}, r"markers names no marker"),
    ("ribs", {"back_mm": 1200.0}, r"back_mm = 1200 reaches past the deck"),
    ("ribs", {"base_mm": 20.0}, r"base_mm = 20.0 is outside 50-1000"),
])
def test_the_bowls_parameters_are_checked_against_their_sources(section, value, match):
    with pytest.raises(ProjectError, match=match):
        project_from_dict(_two_paths(**{section: value}))
