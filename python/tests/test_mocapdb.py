"""The Python package against the engine: imports of the shared takes, MATCH answers equal to
the command line's JSON, EDIT/UNDO bit-exact through numpy, errors as exceptions, threads,
read-only opens. Run by `.ci/run` in a fresh virtual environment (see the README)."""

import glob
import hashlib
import json
import os
import subprocess
import threading

import numpy as np
import pytest

import mocapdb

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.environ.get("MOCAPDB_SHARED", os.path.join(HERE, "..", "..", "..", "shared"))
WALKS = sorted(glob.glob(os.path.join(SHARED, "mocap", "bvh", "cmu-daz-przestr", "07_0*.bvh")))


def shared_walks():
    if not WALKS:
        if os.environ.get("MOCAPDB_REQUIRE_SHARED") == "1":
            pytest.fail(f"MOCAPDB_REQUIRE_SHARED=1 but {SHARED}/mocap is missing")
        pytest.skip(f"SKIPPED: {SHARED}/mocap is missing")
    return WALKS


@pytest.fixture
def db(tmp_path):
    path = tmp_path / "walks.mocapdb"
    with mocapdb.create(str(path)) as d:
        d.import_files(shared_walks())
        yield d


def test_import_and_match(db):
    assert db.names() == [os.path.basename(p)[:-4] for p in WALKS]
    r = db.query('MATCH "07_01"[100:220] LIMIT 5')
    assert len(r) == 5 and r.set == 1
    best = r.matches[0]
    assert best.motion != "07_01" or best.start >= 220 or best.end <= 100
    assert best.score <= r.matches[-1].score
    assert abs(best.start_s - best.start / 120.0) < 1e-3
    records = r.to_records()
    assert [x["rank"] for x in records] == [1, 2, 3, 4, 5]
    assert r.stats["motions"] == len(WALKS) and 0.0 <= r.stats["pruned"] <= 1.0


def test_match_equals_the_command_lines_json(db, tmp_path):
    binary = os.environ.get("MOCAPDB_BIN")
    if not binary:
        pytest.skip("SKIPPED: MOCAPDB_BIN (the mocapdb binary) is not set")
    statement = 'MATCH "07_01"[100:220] ON body LIMIT 5'
    ours = db.query(statement).to_records()
    path = tmp_path / "cli.mocapdb"
    subprocess.run([binary, "import", str(path), *WALKS], check=True, capture_output=True)
    out = subprocess.run(
        [binary, "query", "--format", "json", str(path), statement],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    theirs = json.loads(out)["matches"]
    assert [(m["motion"], m["start"], m["end"]) for m in theirs] == [
        (m["motion"], m["start"], m["end"]) for m in ours
    ]
    for a, b in zip(theirs, ours):
        assert a["distance"] == pytest.approx(b["distance"], rel=1e-12)


def test_edit_and_undo_are_bit_exact_through_numpy(db):
    before = db.motion("07_02").curves.copy()
    assert before.dtype == np.float32 and before.shape == (db.motion("07_02").frame_count, 132)
    out = db.execute(
        'MATCH "07_01"[100:220] IN "07_02" LIMIT 1;'
        ' EDIT "07_01"[100:220] SET smooth(legs, sigma = 3) REPLICATE TO $1'
    )
    assert isinstance(out[0], mocapdb.ResultSet) and "edit 1" in out[1]
    after = db.motion("07_02").curves
    assert not np.array_equal(before, after)
    db.execute("UNDO")
    assert np.array_equal(before, db.motion("07_02").curves)


def test_features_and_skeleton(db):
    m = db.motion("07_01")
    assert m.fps == pytest.approx(120.0, rel=1e-3)
    assert len(m.joints) == len(m.parents) == len(m.offsets) and m.parents[0] is None
    assert m.channels[0].endswith("position")
    cols, x = m.features("body")
    assert len(cols) == 48 and x.shape[1] == 48 and cols[0] == "left_knee.dx"
    assert x.shape[0] == int((m.frame_count - 1) / 120.0 * 30.0 + 0.01) + 1
    cols, x = m.features("rotations")
    assert x.shape == (m.frame_count, len(cols))
    with pytest.raises(mocapdb.Error, match="unknown feature space"):
        m.features("euler")


def test_errors_are_exceptions(db, tmp_path):
    with pytest.raises(mocapdb.QueryError) as e:
        db.query("MATCH 07_01[0:10]")
    assert "^^" in str(e.value) and "07" in str(e.value)
    assert (e.value.line, e.value.column) == (1, 7)
    with pytest.raises(mocapdb.QueryError) as e:
        db.execute('SHOW MOTIONS;\nMATCH "nope"[0:10]')
    assert (e.value.line, e.value.column) == (2, 7), str(e.value)
    with pytest.raises(mocapdb.QueryError, match="LIMIT"):
        db.query('MATCH "07_01"[0:60] LIMIT 0')
    with pytest.raises(mocapdb.Error, match="no motion"):
        db.motion("nope")
    with pytest.raises(mocapdb.DatabaseError):
        mocapdb.open(str(tmp_path / "missing.mocapdb"))
    with pytest.raises(mocapdb.Error):
        db.import_files([str(tmp_path / "missing.bvh")])
    assert issubclass(mocapdb.QueryError, mocapdb.Error)


def test_tags_are_listed_and_narrow_a_search(db):
    db.execute("TAG '07_0*' 'walk'; TAG \"07_03\" 'slow'; UNTAG \"07_06\"")
    rows = db.execute("SHOW MOTIONS")[0]
    tags = {r["name"]: r["tags"] for r in rows}
    assert tags["07_03"] == ["slow", "walk"] and tags["07_06"] == []
    assert tags["07_01"] == ["walk"]
    hits = db.query("MATCH \"07_01\"[100:220] IN TAG 'walk' NOT IN TAG 'slow' LIMIT 5").matches
    assert hits and all(m.motion not in ("07_03", "07_06") for m in hits)
    r = db.query('MATCH "07_01"[100:220] ON angles IN OTHER MOTIONS LIMIT 5')
    assert "degrees" in r.score_unit
    others = r.matches
    assert all(m.motion != "07_01" for m in others)


def test_motions_are_listed_with_their_source_files(db):
    rows = {r["name"]: r for r in db.execute("SHOW MOTIONS")[0]}
    src = rows["07_01"]["source"]
    path = [p for p in WALKS if os.path.basename(p) == "07_01.bvh"][0]
    assert os.path.samefile(src["path"], path)
    assert src["bytes"] == os.path.getsize(path)
    with open(path, "rb") as f:
        assert src["sha256"] == hashlib.sha256(f.read()).hexdigest()
    db.execute('RENAME MOTION "07_01" TO "walk"')
    rows = {r["name"]: r for r in db.execute("SHOW MOTIONS")[0]}
    assert "07_01" not in rows and rows["walk"]["source"] == src


def test_threads_search_alongside(db):
    statement = 'MATCH "07_03"[60:180] LIMIT 3'
    want = [(m.motion, m.start) for m in db.query(statement).matches]
    got, errors = [], []

    def run():
        try:
            for _ in range(5):
                got.append([(m.motion, m.start) for m in db.query(statement).matches])
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=run) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(got) == 15 and all(g == want for g in got)


def test_read_only_open(tmp_path):
    path = str(tmp_path / "ro.mocapdb")
    with mocapdb.create(path) as d:
        d.import_files(shared_walks()[:3])
    ro = mocapdb.open(path, read_only=True)
    assert len(ro.query('MATCH "07_01"[100:220] LIMIT 2')) == 2
    with pytest.raises(mocapdb.Error):
        ro.execute('DELETE MOTION "07_02"')
    assert "07_02" in ro.names()


def test_ctrl_c_cancels_a_running_search(tmp_path):
    import _thread
    import time

    takes = sorted(glob.glob(os.path.join(SHARED, "mocap", "bvh", "cmu-daz-przestr", "*.bvh")))
    if not takes:
        shared_walks()
    d = mocapdb.create(str(tmp_path / "all.mocapdb"))
    d.import_files(takes)
    slow = 'MATCH "14_08"[0:600] WITH lcss(window = 100%, epsilon = 0.5) STRETCH 100% USING SCAN LIMIT 1000'
    timer = threading.Timer(0.2, _thread.interrupt_main)
    started = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        d.query(slow)
    timer.cancel()
    assert time.monotonic() - started < 30
    # The database goes on answering.
    assert len(d.query('MATCH "07_01"[100:220] LIMIT 2')) == 2


def test_to_numpy_and_clip(db):
    r = db.query('MATCH "07_01"[100:220] LIMIT 4')
    a = r.to_numpy()
    assert a.shape == (4,) and list(a["rank"]) == [1, 2, 3, 4]
    assert [str(x) for x in a["motion"]] == [m.motion for m in r.matches]
    assert np.allclose(a["score"], [m.score for m in r.matches]) and (a["cluster"] == -1).all()
    m = db.motion("07_01")
    c = m.clip(100, 220)
    assert c.name == "07_01[100:220]" and c.frame_count == 120
    assert np.array_equal(c.curves, m.curves[100:220])
    cols, x = c.features("rotations")
    full_cols, full = m.features("rotations")
    assert cols == full_cols and np.allclose(x, full[100:220], atol=1e-6)
    with pytest.raises(mocapdb.Error):
        m.clip(10, 5)


def test_import_options(tmp_path):
    walks = shared_walks()
    folder = os.path.dirname(walks[0])
    with mocapdb.create(str(tmp_path / "o.mocapdb")) as d:
        assert d.import_files([walks[0]], name="first") == ["first"]
        with pytest.raises(mocapdb.Error, match="one motion"):
            d.import_files(walks[:2], name="x")
        assert d.import_files([walks[0]], name="first", skip_existing=True) == []
        with pytest.raises(mocapdb.Error, match="already"):
            d.import_files([walks[0]], name="first")
        # Replacing in place: the frame rate given wins, the name stays.
        assert d.import_files([walks[0]], name="first", replace=True, fps=60.0) == ["first"]
        assert d.motion("first").fps == pytest.approx(60.0)
        # A directory is searched; a file that fails to read is skipped with a warning.
        bad = tmp_path / "bad.bvh"
        bad.write_text("HIERARCHY\nROOT x {\n")
        with pytest.warns(UserWarning, match="bad.bvh"):
            got = d.import_files([str(bad), walks[1]], keep_going=True)
        assert got == [os.path.basename(walks[1])[:-4]]
        (tmp_path / "empty").mkdir()
        with pytest.raises(mocapdb.Error, match="no motion file"):
            d.import_files([str(tmp_path / "empty")])
        got = d.import_files([folder], skip_existing=True)
        assert len(got) == len(glob.glob(os.path.join(folder, "*.bvh"))) - 1


def test_curves_are_one_shared_read_only_view(db):
    m = db.motion("07_01")
    c = m.curves
    assert c is m.curves and not c.flags.writeable
    assert c.shape == (m.frame_count, len(m.channels))
    with pytest.raises(ValueError):
        c[0, 0] = 1.0
    assert np.array_equal(c.copy()[5], c[5])


def test_fbx_and_gltf_files_import_each_take_as_a_motion(tmp_path):
    fbx = os.path.join(SHARED, "formats", "fbx", "pab-ozz", "locomotions.fbx")
    glb = os.path.join(SHARED, "formats", "gltf", "bevy-fox", "Fox.glb")
    if not (os.path.exists(fbx) and os.path.exists(glb)):
        if os.environ.get("MOCAPDB_REQUIRE_SHARED") == "1":
            pytest.fail(f"MOCAPDB_REQUIRE_SHARED=1 but {SHARED}/formats is missing")
        pytest.skip(f"SKIPPED: {SHARED}/formats is missing")
    with mocapdb.create(str(tmp_path / "f.mocapdb")) as d:
        got = d.import_files([fbx, glb])
        assert got == ["locomotions/jog", "locomotions/run", "locomotions/walk",
                       "Fox/Survey", "Fox/Walk", "Fox/Run"]
        assert d.import_files([fbx], skip_existing=True) == []
        assert d.import_files([fbx], name="pab", replace=True) == ["pab/jog", "pab/run", "pab/walk"]
        assert d.motion("Fox/Walk").frame_count == 18
