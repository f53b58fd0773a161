"""The Blender extension, headless, under the `bpy` package from PyPI (Blender 4.2 as a Python
module, CPython 3.11 only). Run by `.ci/run` when MOCAPDB_BLENDER_TEST=1 (see the README,
"Blender"); without `bpy` every test is skipped with the reason, or fails under the knob.

What is proved: the scene's BVH takes go into a database as Blender's exporter writes them;
writing edited curves back into an action is the exact inverse of that exporter (the action
exported again gives the edited curves); the panel's search finds the other walks, jump
shows a match, an edit replicated onto the matches changes their actions where the database
changed them, and undo restores the keys; the extension zip passes Blender's own validator
and installs.
"""

import glob
import os
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
BLENDER_DIR = os.path.dirname(HERE)
SHARED = os.environ.get("MOCAPDB_SHARED", os.path.join(HERE, "..", "..", "..", "..", "shared"))
WALKS = sorted(glob.glob(os.path.join(SHARED, "mocap", "bvh", "cmu-daz-przestr", "07_0[1-4].bvh")))

try:
    import bpy
except ImportError as e:  # only CPython 3.11 has a bpy 4.2 wheel
    if os.environ.get("MOCAPDB_BLENDER_TEST") == "1":
        raise
    pytest.skip(f"SKIPPED: the bpy package is not installed ({e})", allow_module_level=True)

sys.path.insert(0, BLENDER_DIR)
import mocapdb  # noqa: E402
import mocapdb_blender  # noqa: E402
from mocapdb_blender import bridge  # noqa: E402

# Blender's exporter writes 6 decimals of a degree; the inverse then the exporter again
# agree to well under a thousandth of a degree (float32 curves in the database).
DEGREES = 2e-3


def walks():
    if len(WALKS) < 4:
        if os.environ.get("MOCAPDB_REQUIRE_SHARED") == "1":
            pytest.fail(f"MOCAPDB_REQUIRE_SHARED=1 but {SHARED}/mocap is missing")
        pytest.skip(f"SKIPPED: {SHARED}/mocap is missing")
    return WALKS


@pytest.fixture
def scene(tmp_path):
    """A fresh scene holding the four CMU walks as BVH imports, the extension registered."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bridge.exporter()
    for path in walks():
        assert bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True) == {"FINISHED"}
    mocapdb_blender.register()
    s = bpy.context.scene
    s.mocapdb.path = str(tmp_path / "scene.mocapdb")
    yield s
    mocapdb_blender.unregister()


def activate(name):
    obj = bpy.data.objects[name]
    bpy.context.view_layer.objects.active = obj
    return obj


def exported(obj, action, tmp_path):
    """The action as Blender's exporter writes it, read back by mocapdb."""
    path = str(tmp_path / "again.bvh")
    bridge.export_action(obj, action, path, bpy.context.scene)
    db = mocapdb.in_memory()
    db.import_files([path])
    return db.motion("again").curves


def keys(action):
    return {
        (fc.data_path, fc.array_index): np.array([kp.co[:] for kp in fc.keyframe_points])
        for fc in action.fcurves
    }


def test_takes_go_in_as_blenders_exporter_writes_them(scene, tmp_path):
    assert bpy.ops.mocapdb.add_takes(active_only=False) == {"FINISHED"}
    db = mocapdb_blender.database(scene.mocapdb)
    assert db.names() == ["07_01", "07_02", "07_03", "07_04"]
    obj = bpy.data.objects["07_02"]
    m = db.motion("07_02")
    start, end = bridge.action_span(obj.animation_data.action)
    assert m.frame_count == end - start + 1
    assert np.allclose(m.curves, exported(obj, obj.animation_data.action, tmp_path), atol=DEGREES)


def test_write_back_inverts_the_exporter(scene, tmp_path):
    activate("07_01")
    assert bpy.ops.mocapdb.add_takes(active_only=True) == {"FINISHED"}
    db = mocapdb_blender.database(scene.mocapdb)
    m = db.motion("07_01")
    before = np.array(m.curves)
    after = before.copy()
    cols = [i for i, c in enumerate(m.channels) if c.startswith(("rShldr.", "lThigh.", "hip."))]
    after[50:90, cols] += np.linspace(0, 12, 40, dtype=np.float32)[:, None]
    obj = bpy.data.objects["07_01"]
    action = obj.animation_data.action
    untouched = keys(action)
    assert bridge.write_back(obj, action, 1, m.channels, before, after) == 3
    again = exported(obj, action, tmp_path)
    assert np.abs(again - after).max() < DEGREES
    # Keys of the other bones are the very keys they were.
    now = keys(action)
    for k, v in untouched.items():
        if not k[0].startswith(('pose.bones["rShldr"]', 'pose.bones["lThigh"]', 'pose.bones["hip"]')):
            assert np.array_equal(now[k], v), k


def searched(scene, limit):
    """Every take added, then the panel's search for 07_01's scene frames 101-220."""
    assert bpy.ops.mocapdb.add_takes(active_only=False) == {"FINISHED"}
    activate("07_01")
    settings = scene.mocapdb
    settings.clip_start, settings.clip_end, settings.limit = 101, 220, limit
    assert bpy.ops.mocapdb.search() == {"FINISHED"}
    return settings


def test_search_jump_edit_and_undo(scene, tmp_path):
    settings = searched(scene, 5)
    assert settings.clip == '"07_01"[100:220]'
    found = [(m.motion, m.start, m.end) for m in settings.matches]
    assert len(found) == 5 and {m for m, _, _ in found} - {"07_01"}
    db = mocapdb_blender.database(settings)
    expected = db.query(settings.statement).to_records()
    assert found == [(r["motion"], r["start"], r["end"]) for r in expected]

    assert bpy.ops.mocapdb.jump(index=1) == {"FINISHED"}
    motion, start, end = found[1]
    assert bpy.context.view_layer.objects.active.name == motion
    assert scene.frame_current == 1 + start and scene.frame_preview_end == end

    originals = {n: keys(bpy.data.actions[n]) for n in {m for m, _, _ in found} | {"07_01"}}
    settings.matches[4].use = False
    settings.operation, settings.amount = "smooth", 6.0
    assert bpy.ops.mocapdb.apply_edit() == {"FINISHED"}
    edited = {"07_01"} | {m for m, _, _ in found[:4]}
    for name in edited:
        obj = bpy.data.objects[name]
        assert np.abs(exported(obj, obj.animation_data.action, tmp_path) - db.motion(name).curves).max() < DEGREES
    # The clip itself changed inside its range only.
    clip_now = keys(bpy.data.actions["07_01"])
    changed = [k for k, v in originals["07_01"].items() if not np.array_equal(clip_now[k], v)]
    assert changed
    for k in changed:
        diff = np.flatnonzero(np.any(clip_now[k] != originals["07_01"][k], axis=1))
        assert 1 + 100 <= clip_now[k][diff[0], 0] and clip_now[k][diff[-1], 0] <= 1 + 220

    assert bpy.ops.mocapdb.undo_edit() == {"FINISHED"}
    for name, old in originals.items():
        now = keys(bpy.data.actions[name])
        for k, v in old.items():
            assert now[k].shape == v.shape, (name, k)
            assert np.abs(now[k] - v).max() < 1e-4, (name, k)


def test_a_timewarp_changes_the_actions_length(scene, tmp_path):
    settings = searched(scene, 2)
    settings.operation, settings.amount = "timewarp", 1.5
    assert bpy.ops.mocapdb.apply_edit() == {"FINISHED"}
    db = mocapdb_blender.database(settings)
    for name in {"07_01"} | {m.motion for m in settings.matches}:
        obj = bpy.data.objects[name]
        now = db.motion(name).curves
        again = exported(obj, obj.animation_data.action, tmp_path)
        assert again.shape == now.shape and np.abs(again - now).max() < DEGREES
    assert db.motion("07_01").frame_count > 317


def test_errors_are_reports_not_crashes(scene):
    activate("07_01")
    with pytest.raises(RuntimeError, match="add the active armature"):
        bpy.ops.mocapdb.search()
    assert bpy.ops.mocapdb.add_takes(active_only=True) == {"FINISHED"}
    scene.mocapdb.clip_start, scene.mocapdb.clip_end = 100, 5000
    with pytest.raises(RuntimeError, match="frame"):
        bpy.ops.mocapdb.search()
    with pytest.raises(RuntimeError, match="search first"):
        bpy.ops.mocapdb.apply_edit()


def test_the_zip_validates_and_installs(tmp_path):
    wheel = os.environ.get("MOCAPDB_WHEEL")
    if not wheel:
        pytest.skip("SKIPPED: MOCAPDB_WHEEL (the built mocapdb wheel) is not set")
    out = subprocess.run(
        [sys.executable, os.path.join(BLENDER_DIR, "build.py"), "--wheel", wheel, "--out", str(tmp_path)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    zips = glob.glob(str(tmp_path / "mocapdb-*.zip"))
    assert len(zips) == 1, out
    cli = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    check = subprocess.run([sys.executable, cli, "validate", zips[0]], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    # Installed by Blender itself, into a user folder of this test's own (a fresh process:
    # Blender reads BLENDER_USER_EXTENSIONS when it starts).
    install = subprocess.run(
        [sys.executable, "-c", INSTALL, zips[0]],
        capture_output=True,
        text=True,
        env={**os.environ, "BLENDER_USER_EXTENSIONS": str(tmp_path / "extensions")},
    )
    assert install.returncode == 0, install.stdout + install.stderr
    assert "installed" in install.stdout
    site = glob.glob(str(tmp_path / "extensions" / ".local" / "lib" / "python3*" / "site-packages" / "mocapdb"))
    assert site and glob.glob(os.path.join(site[0], "mocapdb*.so"))


INSTALL = """
import sys, bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
assert bpy.ops.extensions.package_install_files(filepath=sys.argv[1], repo="user_default") == {"FINISHED"}
assert "bl_ext.user_default.mocapdb" in sys.modules and hasattr(bpy.types.Scene, "mocapdb")
print("installed")
"""


def test_a_glb_written_by_mocapdb_opens_as_an_armature_with_its_action(tmp_path):
    """EXPORT ... TO 'x.glb' (docs/design.md, "FBX and glTF"): Blender's own glTF importer
    makes an armature of every joint, a mesh skinned to it, and one action per clip."""
    db = mocapdb.in_memory()
    db.import_files(walks()[:1])
    path = tmp_path / "clip.glb"
    db.execute(f"EXPORT \"07_01\"[100:220] TO '{path}'")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.import_scene.gltf(filepath=str(path)) == {"FINISHED"}
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert len(armatures) == 1
    assert {b.name for b in armatures[0].data.bones} == set(db.motion("07_01").joints)
    actions = list(bpy.data.actions)
    assert len(actions) == 1
    start, end = actions[0].frame_range
    # 120 frames at 120 fps, imported on Blender's scene rate (24 fps): one second.
    assert abs((end - start) / bpy.context.scene.render.fps - 119 / 120) < 0.05
    assert any(o.type == "MESH" and o.find_armature() == armatures[0] for o in bpy.data.objects)
