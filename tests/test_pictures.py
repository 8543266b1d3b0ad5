"""--report-dir pictures: upright in the stage's own up axis, from the front, the stretch in view."""

import numpy as np
import pytest

import usdbuild
from test_poses import skeleton
from usd_skin_transfer import transfer_stage
from usd_skin_transfer.quality import pictures
from usd_skin_transfer.quality.body_axes import view_frame
from usd_skin_transfer.quality.skeleton_roles import find_roles
from usd_skin_transfer.quality.views import project, stretch_view, view_axes

Y_UP, Z_UP = (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def _frame(style="mixamo", rotation=None, up="Y", names=None):
    paths, parents, bind = skeleton(style, rotation=rotation)
    roles = find_roles(names or paths, parents)
    return view_frame(bind[:, 3, :3], roles, up)


def test_view_frame_is_upright_in_the_stage_up_axis():
    y = _frame()
    assert np.allclose(y.up, Y_UP) and np.allclose(y.left, (1, 0, 0)) and np.allclose(y.front, (0, 0, 1))
    z = _frame(rotation=usdbuild.Y_TO_Z, up="Z")
    assert np.allclose(z.up, Z_UP) and np.allclose(z.left, (1, 0, 0)) and np.allclose(z.front, (0, -1, 0))
    # No joint roles at all: the stage's axis still decides, the front is its convention.
    unnamed = [f"b{i}" for i in range(17)]
    z = _frame(rotation=usdbuild.Y_TO_Z, up="Z", names=unnamed)
    assert np.allclose(z.up, Z_UP) and np.allclose(z.front, (0, -1, 0))


def test_a_body_lying_against_the_stage_axis_is_still_shown_standing():
    # A Y-up rig on a stage that says Z (nobody rotated it): hips -> head wins.
    y = _frame(up="Z")
    assert np.allclose(y.up, Y_UP)


def _captured_picture(monkeypatch, stage_path, tmp_path):
    """Run the pipeline with pictures; returns the rest points and the axes they were drawn with."""
    pytest.importorskip("matplotlib")
    seen = []
    original = pictures.garment_picture

    def spy(path, title, points, faces, status, panels, axes=None, view=None):
        seen.append((np.asarray(points), axes, view, panels))
        return original(path, title, points, faces, status, panels, axes, view)

    monkeypatch.setattr(pictures, "garment_picture", spy)
    transfer_stage(stage_path, tmp_path / "out.usda", report_dir=tmp_path / "pictures")
    assert (tmp_path / "pictures" / "Char_Garments_Shirt.png").is_file()
    return seen[0]


@pytest.mark.parametrize("z_up", [False, True], ids=["Y-up", "Z-up"])
def test_the_projection_follows_the_stage_up_axis(tmp_path, monkeypatch, z_up):
    c = usdbuild.make_character(str(tmp_path / "char.usda"))
    if z_up:
        usdbuild.make_z_up(c.stage)
        c.stage.GetRootLayer().Save()
    points, axes, view, panels = _captured_picture(monkeypatch, tmp_path / "char.usda", tmp_path)
    up = Z_UP if z_up else Y_UP
    assert np.allclose(axes[1], up) and np.allclose(view[1], up)
    xy, depth = project(points, *axes)
    # The torso tube stands upright: its height on the picture is its height along the stage's
    # up axis, its width across the body, and the viewer looks at its front.
    height = np.ptp(points @ np.asarray(up))
    assert np.ptp(xy[:, 1]) == pytest.approx(height)
    assert np.ptp(xy[:, 1]) > np.ptp(xy[:, 0])
    assert np.allclose(axes[2], (0, -1, 0) if z_up else (0, 0, 1))


def test_the_worst_pose_is_seen_side_on():
    axes = ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0))
    rest = np.random.default_rng(0).normal(size=(50, 3))
    faces = np.array([[i, i + 1, i + 2] for i in range(48)])
    values = np.full(len(faces), 0.3)
    forward = rest + (0, 0.1, 0.6)                           # a knee coming forward (sitting)
    assert stretch_view(rest, forward, faces, values, axes)[1] in ("left", "right")
    raised = rest + (0.4, 0.6, 0.0)                          # arms raised in the frontal plane
    assert stretch_view(rest, raised, faces, values, axes) == (0.0, "front")
    # A little forward motion does not leave the front; much of it does.
    assert stretch_view(rest, rest + (0.5, 0.3, 0.1), faces, values, axes)[1] == "front"
    assert stretch_view(rest, rest + (0.2, 0.0, 0.5), faces, values, axes)[1] != "front"


def test_view_axes_walk_round_the_body():
    axes = ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0))
    right, up, toward = view_axes(axes, 90.0)
    assert np.allclose(toward, (1, 0, 0)) and np.allclose(up, (0, 1, 0)) and np.allclose(right, (0, 0, -1))
    assert np.allclose(view_axes(axes, 0.0)[0], (1, 0, 0))


def test_panels_take_the_shape_of_the_garment():
    widths, height = pictures.panel_widths([(0, 1, 0, 2), (0, 2, 0, 1), (0, 1, 0, 1)])
    assert widths[0] == pytest.approx(height / 2) and widths[1] == pytest.approx(2 * height)
    wide, low = pictures.panel_widths([(0, 40, 0, 1)] * 3)
    assert sum(wide) <= pictures.MAX_WIDTH + 1e-9 and low < pictures.PANEL_HEIGHT
