"""Between Blender armature actions and mocapdb motions, without any UI.

An action goes into the database as the BVH that Blender's own exporter (io_anim_bvh) writes
for its armature, so the database holds exactly what Blender's BVH round trip would give.
An edited motion comes back by inverting that exporter: for a bone with armature-space rest
matrix M, the exporter writes the rotation R = M @ B @ M^-1 of the pose basis B (and the
location M @ t + offset of its basis translation t), so the keys written back are
B = M^-1 @ R @ M and t = M^-1 @ (location - offset). Only the frames and bones an edit
changed are rewritten; other keys are left as they were.
"""

import math
import os
import tempfile

import bpy
from mathutils import Euler, Quaternion, Vector


def exporter():
    """Blender's BVH exporter module (the bundled io_anim_bvh add-on, enabled if needed)."""
    import addon_utils

    addon_utils.enable("io_anim_bvh", default_set=True)
    from io_anim_bvh import export_bvh

    return export_bvh


def motion_name(action):
    """The database name of an action: its name, with double quotes (which would end a
    quoted name in a statement) replaced."""
    return action.name.replace('"', "'")


class _ExportContext:
    """What the exporter reads of a context: the armature and the scene."""

    def __init__(self, obj, scene):
        self.object = obj
        self.scene = scene


def action_span(action):
    """The first and last frame (inclusive, whole frames) of an action's keys."""
    start, end = action.frame_range
    return int(math.floor(start + 0.5)), int(math.floor(end + 0.5))


def export_action(obj, action, path, scene):
    """Writes armature `obj` playing `action` as a BVH file at `path`, one BVH frame per
    scene frame of the action's span, and returns the span's first frame."""
    anim = obj.animation_data_create()
    saved = anim.action
    anim.action = action
    start, end = action_span(action)
    try:
        exporter().write_armature(_ExportContext(obj, scene), path, start, end, rotate_mode="NATIVE")
    finally:
        anim.action = saved
    return start


def add_takes(db, takes, scene, replace=True):
    """Imports each `(armature, action)` of `takes` into `db` (one transaction for all) and
    returns {motion name: {"object", "action", "start"}} for the scene's record."""
    record = {}
    with tempfile.TemporaryDirectory(prefix="mocapdb-blender-") as tmp:
        paths = []
        for obj, action in takes:
            name = motion_name(action)
            path = os.path.join(tmp, name + ".bvh")
            start = export_action(obj, action, path, scene)
            paths.append(path)
            record[name] = {"object": obj.name, "action": action.name, "start": start}
        db.import_files(paths, replace=replace)
    return record


def channel_layout(channels):
    """Per joint, its location columns (x, y, z) or None and its rotation columns in the
    file's order with their axes, from channel names such as `hip.Zrotation`."""
    layout = {}
    for i, channel in enumerate(channels):
        joint, _, kind = channel.rpartition(".")
        entry = layout.setdefault(joint, {"loc": {}, "rot": []})
        axis = kind[:1].upper()
        if kind.endswith("position"):
            entry["loc"][axis] = i
        elif kind.endswith("rotation"):
            entry["rot"].append((axis, i))
    for entry in layout.values():
        loc = entry["loc"]
        entry["loc"] = (loc["X"], loc["Y"], loc["Z"]) if set(loc) == {"X", "Y", "Z"} else None
    return layout


def changed(before, after):
    """The first changed frame and the changed joints' columns between two curve arrays
    (frames x channels): None if nothing changed. A change of length (a timewarp) changes
    every frame from the first that differs to the end."""
    import numpy as np

    common = min(len(before), len(after))
    diff = before[:common] != after[:common]
    rows = np.flatnonzero(diff.any(axis=1))
    if len(before) == len(after):
        if len(rows) == 0:
            return None
        return int(rows[0]), int(rows[-1]) + 1, np.flatnonzero(diff.any(axis=0))
    first = int(rows[0]) if len(rows) else common
    return first, len(after), np.arange(after.shape[1])


def _rotation_order(entry):
    order = "".join(axis for axis, _ in entry["rot"])
    return order if sorted(order) == ["X", "Y", "Z"] else None


def _basis_rotations(pose_bone, entry, rows, seed):
    """The pose basis rotations of `rows` (values of one frame each) for the bone's rotation
    mode: the data path and one tuple per row, kept continuous from `seed`."""
    order = _rotation_order(entry)
    rest = pose_bone.bone.matrix_local.to_3x3()
    rest_inv = rest.inverted()
    mode = pose_bone.rotation_mode
    out = []
    prev = seed
    for row in rows:
        xyz = [0.0, 0.0, 0.0]
        for axis, column in entry["rot"]:
            xyz["XYZ".index(axis)] = math.radians(row[column])
        basis = rest_inv @ Euler(xyz, order[::-1]).to_matrix() @ rest
        if mode in ("QUATERNION", "AXIS_ANGLE"):
            q = basis.to_quaternion()
            if prev is not None:
                q.make_compatible(Quaternion(prev))
            value = tuple(q)
            if mode == "AXIS_ANGLE":
                axis, angle = q.to_axis_angle()
                value_out = (angle, *axis)
            else:
                value_out = value
        else:
            e = basis.to_euler(mode, Euler(prev, mode)) if prev is not None else basis.to_euler(mode)
            value = tuple(e)
            value_out = value
        prev = value
        out.append(value_out)
    return _rotation_path(mode)[0], out


def _rotation_path(mode):
    """The pose bone property that holds rotations in `mode`, and its width."""
    if mode == "QUATERNION":
        return "rotation_quaternion", 4
    if mode == "AXIS_ANGLE":
        return "rotation_axis_angle", 4
    return "rotation_euler", 3


def _basis_locations(pose_bone, entry, rows):
    bone = pose_bone.bone
    rest_inv = bone.matrix_local.to_3x3().inverted()
    offset = bone.head_local - bone.parent.head_local if bone.parent else bone.head_local
    x, y, z = entry["loc"]
    return [tuple(rest_inv @ (Vector((row[x], row[y], row[z])) - offset)) for row in rows]


def _put_keys(action, group, data_path, index, frames, values, clear_to):
    """Replaces the keys of one curve in [frames[0], clear_to) with `values` at `frames`."""
    fc = action.fcurves.find(data_path, index=index)
    if fc is None:
        fc = action.fcurves.new(data_path, index=index, action_group=group)
    points = fc.keyframe_points
    lo = frames[0] if frames else clear_to
    for k in reversed(range(len(points))):
        if lo - 0.5 <= points[k].co[0] < clear_to - 0.5:
            points.remove(points[k], fast=True)
    for f, v in zip(frames, values):
        points.insert(f, v, options={"FAST"}).interpolation = "LINEAR"
    fc.update()


def _seed(action, data_path, width, frame):
    """The curve values of a bone's rotation just before `frame` (to keep eulers and
    quaternions continuous with what stays), or None where there are none."""
    curves = [action.fcurves.find(data_path, index=i) for i in range(width)]
    if any(c is None for c in curves):
        return None
    return tuple(c.evaluate(frame) for c in curves)


def _span_for(action, data_path, width, first, end, frames):
    """The motion frames to write one property over: the changed span, or every frame when
    one of its curves does not exist yet (a curve keyed over a span holds its end values
    outside it, which would change frames the edit left alone)."""
    if any(action.fcurves.find(data_path, index=i) is None for i in range(width)):
        return 0, frames
    return first, end


def write_back(obj, action, start, channels, before, after):
    """Rewrites the keys of `action` (played by armature `obj`, motion frame 0 at scene
    frame `start`) where motion curves `after` differ from `before` (both frames x
    channels, as `mocapdb.Motion.curves`). Returns the number of bones rewritten."""
    span = changed(before, after)
    if span is None:
        return 0
    first, end, columns = span
    columns = set(int(c) for c in columns)
    # Keys after the change stay, unless the length changed (a timewarp shifts them all).
    same_length = len(before) == len(after)
    longest = max(len(before), len(after))
    rewritten = 0
    for joint, entry in channel_layout(channels).items():
        pose_bone = obj.pose.bones.get(joint)
        if pose_bone is None:
            continue
        prefix = 'pose.bones["{}"].'.format(bpy.utils.escape_identifier(joint))
        rotate = _rotation_order(entry) is not None and columns.intersection(c for _, c in entry["rot"])
        move = entry["loc"] is not None and columns.intersection(entry["loc"])
        if rotate:
            path, width = _rotation_path(pose_bone.rotation_mode)
            lo, hi = _span_for(action, prefix + path, width, first, end, len(after))
            frames = [start + f for f in range(lo, hi)]
            # Axis-angle keys are not a continuity seed for quaternions.
            keep = lo > 0 and pose_bone.rotation_mode != "AXIS_ANGLE"
            seed = _seed(action, prefix + path, width, frames[0] - 1) if keep else None
            path, values = _basis_rotations(pose_bone, entry, after[lo:hi], seed)
            clear_to = start + (hi if same_length else longest)
            for i in range(width):
                _put_keys(action, joint, prefix + path, i, frames, [v[i] for v in values], clear_to)
        if move:
            lo, hi = _span_for(action, prefix + "location", 3, first, end, len(after))
            frames = [start + f for f in range(lo, hi)]
            values = _basis_locations(pose_bone, entry, after[lo:hi])
            clear_to = start + (hi if same_length else longest)
            for i in range(3):
                _put_keys(action, joint, prefix + "location", i, frames, [v[i] for v in values], clear_to)
        rewritten += bool(rotate or move)
    return rewritten
