"""mocapdb in Blender: put the scene's takes in a database, search the selected frames of the
active action, jump to each match, and replicate an edit onto the matches' actions.

The panel is in the 3D Viewport's sidebar (N), tab "mocapdb". Each take is stored as the BVH
Blender's exporter writes for its armature (see bridge.py), named after its action; the
scene remembers which armature and action each motion came from. An edit runs in the
database (`EDIT ... REPLICATE TO`), and the frames it changed are written back into the
actions as keys; "Undo edit" runs the database's `UNDO` and writes the restored frames
back the same way.
"""

import json

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from . import bridge

_databases = {}


def database(settings):
    """The open database of the scene's settings (created on first use), kept open so its
    session's result sets last."""
    import mocapdb

    path = bpy.path.abspath(settings.path)
    if path not in _databases:
        import os

        _databases[path] = mocapdb.open(path) if os.path.exists(path) else mocapdb.create(path)
    return _databases[path]


def close_all():
    """Forgets every open database (on unregister, and for tests)."""
    _databases.clear()


def takes_of(scene):
    """{motion: {"object", "action", "start"}} of the takes added from this scene."""
    try:
        return json.loads(scene.mocapdb.takes or "{}")
    except ValueError:
        return {}


def quoted(name):
    return '"{}"'.format(name)


class MocapdbMatch(bpy.types.PropertyGroup):
    """One match of the last search, in its motion's own frames."""

    motion: StringProperty(name="Motion")
    start: IntProperty(name="Start")
    end: IntProperty(name="End")
    score: FloatProperty(name="Score")
    use: BoolProperty(name="Edit", default=True, description="Replicate the edit onto this match")


class MocapdbSettings(bpy.types.PropertyGroup):
    """The scene's database, search and edit settings."""

    path: StringProperty(
        name="Database",
        subtype="FILE_PATH",
        default="//mocap.mocapdb",
        description="The mocapdb database file (created if missing)",
    )
    takes: StringProperty(name="Takes", description="JSON: the armature and action of each motion")
    clip_start: IntProperty(name="From", default=1, description="First frame of the clip to search for")
    clip_end: IntProperty(name="To", default=60, description="Last frame of the clip (inclusive)")
    measure: EnumProperty(
        name="Measure",
        items=[
            ("euclidean", "Euclidean", "Frame by frame, same length"),
            ("dtw", "DTW", "Dynamic time warping: matches may be faster or slower"),
        ],
        default="euclidean",
    )
    space: EnumProperty(
        name="Space",
        items=[
            ("rotations", "Rotations", "Joint rotations of the skeleton"),
            ("positions", "Positions", "Joint positions"),
            ("body", "Body", "Canonical body: across skeletons and frame rates"),
        ],
        default="rotations",
    )
    limit: IntProperty(name="Matches", default=10, min=1, max=1000)
    clip: StringProperty(name="Clip", description="The last search's clip, as the language writes it")
    clip_motion: StringProperty(name="Clip motion")
    statement: StringProperty(name="Last search")
    matches: CollectionProperty(type=MocapdbMatch)
    active: IntProperty(name="Active match")
    operation: EnumProperty(
        name="Edit",
        items=[
            ("smooth", "Smooth", "Gaussian smoothing; amount = sigma in frames"),
            ("exaggerate", "Exaggerate", "Scale every band around the trend; amount = factor"),
            ("timewarp", "Timewarp", "Re-time the range; amount = time scale"),
        ],
        default="smooth",
    )
    amount: FloatProperty(name="Amount", default=3.0, min=0.01, max=100.0)
    edited: StringProperty(name="Edited", description="JSON: the motions the last edit changed")


def _report_error(op, e):
    op.report({"ERROR"}, str(e))
    return {"CANCELLED"}


def _armature_takes(context, active_only):
    if active_only:
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE" or not (obj.animation_data and obj.animation_data.action):
            return None
        return [(obj, obj.animation_data.action)]
    return [
        (o, o.animation_data.action)
        for o in context.scene.objects
        if o.type == "ARMATURE" and o.animation_data and o.animation_data.action
    ]


class MOCAPDB_OT_add_takes(bpy.types.Operator):
    """Store the scene's armature actions (or the active armature's) in the database"""

    bl_idname = "mocapdb.add_takes"
    bl_label = "Add Takes"
    bl_options = {"REGISTER"}

    active_only: BoolProperty(name="Active armature only", default=False)

    def execute(self, context):
        settings = context.scene.mocapdb
        takes = _armature_takes(context, self.active_only)
        if not takes:
            self.report({"ERROR"}, "no armature with an action to add")
            return {"CANCELLED"}
        try:
            record = bridge.add_takes(database(settings), takes, context.scene)
        except Exception as e:  # mocapdb.Error and I/O errors alike go to the user
            return _report_error(self, e)
        known = takes_of(context.scene)
        known.update(record)
        settings.takes = json.dumps(known)
        self.report({"INFO"}, "added {} take(s)".format(len(record)))
        return {"FINISHED"}


def _active_take(context):
    """The motion name and record of the active armature's action, if it was added."""
    obj = context.active_object
    action = obj.animation_data.action if obj and obj.animation_data else None
    if action is None:
        return None, None
    name = bridge.motion_name(action)
    return name, takes_of(context.scene).get(name)


def clip_of(settings, motion, take):
    """The panel's frames of the active take as a clip of the language: `"name"[a:b]`."""
    a = settings.clip_start - take["start"]
    b = settings.clip_end - take["start"] + 1
    return "{}[{}:{}]".format(quoted(motion), a, b)


def search_statement(settings, clip):
    measure = "" if settings.measure == "euclidean" else " WITH dtw"
    return "MATCH {} ON {}{} LIMIT {}".format(clip, settings.space, measure, settings.limit)


class MOCAPDB_OT_clip_from_preview(bpy.types.Operator):
    """Take the clip's frames from the scene's preview range"""

    bl_idname = "mocapdb.clip_from_preview"
    bl_label = "From Preview Range"

    def execute(self, context):
        scene = context.scene
        if not scene.use_preview_range:
            self.report({"ERROR"}, "the scene has no preview range (Alt+P in the timeline)")
            return {"CANCELLED"}
        scene.mocapdb.clip_start = scene.frame_preview_start
        scene.mocapdb.clip_end = scene.frame_preview_end
        return {"FINISHED"}


class MOCAPDB_OT_search(bpy.types.Operator):
    """Find the clip's most similar occurrences in the database"""

    bl_idname = "mocapdb.search"
    bl_label = "Search"

    def execute(self, context):
        settings = context.scene.mocapdb
        motion, take = _active_take(context)
        if take is None:
            self.report({"ERROR"}, "add the active armature's action to the database first")
            return {"CANCELLED"}
        clip = clip_of(settings, motion, take)
        statement = search_statement(settings, clip)
        try:
            result = database(settings).query(statement)
        except Exception as e:
            return _report_error(self, e)
        settings.statement, settings.clip, settings.clip_motion = statement, clip, motion
        settings.matches.clear()
        for m in result.matches:
            item = settings.matches.add()
            item.motion, item.start, item.end, item.score = m.motion, m.start, m.end, m.score
        self.report({"INFO"}, "{} match(es)".format(len(result)))
        return {"FINISHED"}


class MOCAPDB_OT_jump(bpy.types.Operator):
    """Show this match: select its armature, play its action, set the preview range to it"""

    bl_idname = "mocapdb.jump"
    bl_label = "Jump to Match"

    index: IntProperty(name="Match", default=0)

    def execute(self, context):
        scene = context.scene
        settings = scene.mocapdb
        if not 0 <= self.index < len(settings.matches):
            return {"CANCELLED"}
        m = settings.matches[self.index]
        take = takes_of(scene).get(m.motion)
        obj = bpy.data.objects.get(take["object"]) if take else None
        action = bpy.data.actions.get(take["action"]) if take else None
        if obj is None or action is None:
            self.report({"ERROR"}, "motion '{}' has no armature or action in this file".format(m.motion))
            return {"CANCELLED"}
        obj.animation_data_create().action = action
        for o in context.view_layer.objects:
            o.select_set(o == obj)
        context.view_layer.objects.active = obj
        scene.use_preview_range = True
        scene.frame_preview_start = take["start"] + m.start
        scene.frame_preview_end = take["start"] + m.end - 1
        scene.frame_current = take["start"] + m.start
        settings.active = self.index
        return {"FINISHED"}


def _curves_of(db, names):
    return {n: db.motion(n).curves for n in names}


def _write_edits(context, db, before):
    """Writes back into the actions what changed in the motions of `before`."""
    takes = takes_of(context.scene)
    changed = 0
    for name, old in before.items():
        take = takes.get(name)
        obj = bpy.data.objects.get(take["object"]) if take else None
        action = bpy.data.actions.get(take["action"]) if take else None
        if obj is None or action is None:
            continue
        m = db.motion(name)
        changed += bridge.write_back(obj, action, take["start"], m.channels, old, m.curves) > 0
    return changed


class MOCAPDB_OT_apply_edit(bpy.types.Operator):
    """Edit the searched clip and replicate the edit onto the ticked matches' actions"""

    bl_idname = "mocapdb.apply_edit"
    bl_label = "Apply to Clip and Matches"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        settings = context.scene.mocapdb
        if not settings.statement:
            self.report({"ERROR"}, "search first")
            return {"CANCELLED"}
        ranks = [str(i + 1) for i, m in enumerate(settings.matches) if m.use]
        if not ranks:
            self.report({"ERROR"}, "no match is ticked")
            return {"CANCELLED"}
        parameter = {"smooth": "sigma", "exaggerate": "amount", "timewarp": "scale"}[settings.operation]
        edit = "EDIT {} SET {}({} = {:g}) REPLICATE TO $last[{}]".format(
            settings.clip, settings.operation, parameter, settings.amount, ", ".join(ranks)
        )
        names = {settings.clip_motion} | {settings.matches[int(r) - 1].motion for r in ranks}
        try:
            db = database(settings)
            before = _curves_of(db, names)
            # The search runs again first, so $last is the list shown whatever the session saw.
            db.execute(settings.statement + "; " + edit)
            changed = _write_edits(context, db, before)
        except Exception as e:
            return _report_error(self, e)
        settings.edited = json.dumps(sorted(names))
        self.report({"INFO"}, "edited {} action(s)".format(changed))
        return {"FINISHED"}


class MOCAPDB_OT_undo_edit(bpy.types.Operator):
    """Undo the database's newest edit and restore the frames it changed in the actions"""

    bl_idname = "mocapdb.undo_edit"
    bl_label = "Undo Edit"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        settings = context.scene.mocapdb
        names = json.loads(settings.edited or "[]")
        try:
            db = database(settings)
            before = _curves_of(db, names)
            db.execute("UNDO")
            changed = _write_edits(context, db, before)
        except Exception as e:
            return _report_error(self, e)
        settings.edited = ""
        self.report({"INFO"}, "restored {} action(s)".format(changed))
        return {"FINISHED"}


class MOCAPDB_UL_matches(bpy.types.UIList):
    """The last search's matches: tick to edit, click the arrow to jump."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.prop(item, "use", text="")
        row.label(text="{}  [{}:{}]  {:.3f}".format(item.motion, item.start, item.end, item.score))
        row.operator("mocapdb.jump", text="", icon="PLAY").index = index


class MOCAPDB_PT_panel(bpy.types.Panel):
    """The mocapdb panel of the 3D Viewport's sidebar."""

    bl_label = "mocapdb"
    bl_idname = "MOCAPDB_PT_panel"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "mocapdb"

    def draw(self, context):
        settings = context.scene.mocapdb
        layout = self.layout
        layout.prop(settings, "path")
        row = layout.row(align=True)
        row.operator("mocapdb.add_takes", text="Add Scene Takes").active_only = False
        row.operator("mocapdb.add_takes", text="Add Active").active_only = True
        box = layout.box()
        row = box.row(align=True)
        row.prop(settings, "clip_start")
        row.prop(settings, "clip_end")
        box.operator("mocapdb.clip_from_preview")
        box.prop(settings, "space")
        box.prop(settings, "measure")
        box.prop(settings, "limit")
        box.operator("mocapdb.search", icon="VIEWZOOM")
        layout.template_list("MOCAPDB_UL_matches", "", settings, "matches", settings, "active")
        box = layout.box()
        box.prop(settings, "operation")
        box.prop(settings, "amount")
        box.operator("mocapdb.apply_edit")
        box.operator("mocapdb.undo_edit")


CLASSES = (
    MocapdbMatch,
    MocapdbSettings,
    MOCAPDB_OT_add_takes,
    MOCAPDB_OT_clip_from_preview,
    MOCAPDB_OT_search,
    MOCAPDB_OT_jump,
    MOCAPDB_OT_apply_edit,
    MOCAPDB_OT_undo_edit,
    MOCAPDB_UL_matches,
    MOCAPDB_PT_panel,
)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.mocapdb = PointerProperty(type=MocapdbSettings)


def unregister():
    del bpy.types.Scene.mocapdb
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
    close_all()
