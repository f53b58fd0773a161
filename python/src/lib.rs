//! The `mocapdb` Python module: a thin layer over the engine's [`MotionDb`] (docs/design.md
//! 15). Statements run through the same executor as the shell, with the GIL released while
//! the engine works; results become Python objects; motions become numpy arrays (copied:
//! the engine keeps curves channel-major and numpy users expect frames x channels); engine
//! errors become `mocapdb.Error` subclasses, never a crash.

use mocapdb_engine::database::import::OnExisting;
use mocapdb_engine::database::{ImportOptions, MotionDb, import_order};
use mocapdb_engine::execute::{Output, Session};
use mocapdb_engine::formats::{BvhOptions, LoadOptions, load_named};
use mocapdb_engine::search::Found;
use mocapdb_engine::{Error as EngineError, FeatureSpace};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::sync::Mutex;

/// Motions per staged import transaction: the files are already in memory, so this only
/// bounds one transaction's size.
const IMPORT_BATCH_MOTIONS: usize = 64;

create_exception!(
    mocapdb,
    Error,
    PyException,
    "Base class of every error mocapdb raises."
);
create_exception!(
    mocapdb,
    QueryError,
    Error,
    "A statement that does not parse or cannot run: the message points at the offending column."
);
create_exception!(
    mocapdb,
    DatabaseError,
    Error,
    "A database that cannot be opened, read or written (missing, damaged, busy, read-only)."
);

/// An engine error as the Python exception that says what kind it is.
fn py_err(e: EngineError) -> PyErr {
    match e {
        EngineError::Query { message, position } => {
            let err = QueryError::new_err(message);
            Python::attach(|py| {
                let value = err.value(py);
                // Attributes on the exception object; setting them cannot fail on a fresh one.
                let _ = value.setattr("line", position.0);
                let _ = value.setattr("column", position.1);
            });
            err
        }
        EngineError::Cancelled => PyKeyboardInterrupt::new_err("cancelled"),
        e @ (EngineError::Io { .. } | EngineError::Storage(_)) => {
            DatabaseError::new_err(e.to_string())
        }
        e => Error::new_err(e.to_string()),
    }
}

/// Runs `work` on another thread with the GIL released, checking for Python signals while it
/// runs: Ctrl-C (KeyboardInterrupt) sets the engine's interrupt flag, so the statement stops
/// at its next step having written nothing, and the interrupt is raised here.
fn cancellable<T: Send>(
    py: Python<'_>,
    db: &MotionDb,
    work: impl FnOnce() -> Result<T, EngineError> + Send,
) -> PyResult<T> {
    use std::sync::atomic::Ordering;
    let flag = db.interrupt_flag();
    std::thread::scope(|scope| {
        let handle = scope.spawn(work);
        while !handle.is_finished() {
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(2)));
            if let Err(interrupt) = py.check_signals() {
                flag.store(true, Ordering::SeqCst);
                let _ = py.detach(|| handle.join());
                flag.store(false, Ordering::SeqCst);
                return Err(interrupt);
            }
        }
        match handle.join() {
            Ok(r) => r.map_err(py_err),
            Err(_) => Err(Error::new_err(
                "the engine panicked (a bug: please report it)",
            )),
        }
    })
}

/// A mocapdb database file (or an in-memory one), with a session whose result sets
/// (`$1`, `$last`) last as long as this object.
#[pyclass(module = "mocapdb")]
struct Database {
    db: MotionDb,
    session: Mutex<Session>,
}

impl Database {
    fn of(db: MotionDb) -> Database {
        Database {
            db,
            session: Mutex::new(Session::new()),
        }
    }

    /// Every statement of `src` in this object's session, cancellable by Ctrl-C.
    fn run(&self, py: Python<'_>, src: &str) -> PyResult<Vec<Output>> {
        cancellable(py, &self.db, || {
            let mut session = self.session.lock().unwrap_or_else(|p| p.into_inner());
            let mut out = Vec::new();
            self.db
                .execute_each_in(&mut session, src, |o| out.push(o))
                .map(|()| out)
        })
    }
}

/// Opens an existing database file; `read_only=True` takes no write lock and refuses
/// statements that write.
#[pyfunction]
#[pyo3(signature = (path, read_only = false))]
fn open(py: Python<'_>, path: PathBuf, read_only: bool) -> PyResult<Database> {
    let db = py
        .detach(|| {
            if read_only {
                MotionDb::open_read_only(&path)
            } else {
                MotionDb::open(&path)
            }
        })
        .map_err(py_err)?;
    Ok(Database::of(db))
}

/// Creates a new database file (an error if it exists).
#[pyfunction]
fn create(py: Python<'_>, path: PathBuf) -> PyResult<Database> {
    let db = py.detach(|| MotionDb::create(&path)).map_err(py_err)?;
    Ok(Database::of(db))
}

/// A database held in memory only (for tests and notebooks).
#[pyfunction]
fn in_memory() -> PyResult<Database> {
    Ok(Database::of(MotionDb::in_memory().map_err(py_err)?))
}

#[pymethods]
impl Database {
    /// Imports motion files (BVH, AMC, FBX, glTF/GLB; directories are searched recursively),
    /// each named after its file stem (`stem/take` for each take of an FBX or glTF file with
    /// several; `name` replaces the stem, for one file), with the options of `mocapdb import`.
    /// Names are checked before anything is read; then all files or, if one fails to read
    /// (without `keep_going`), a name is taken (without `skip_existing` / `replace`), or
    /// Ctrl-C, none of them go in. Returns the names imported; with `keep_going` each file
    /// that failed is reported as a Python warning.
    #[pyo3(signature = (paths, *, name = None, skip_existing = false, replace = false,
        keep_going = false, fps = None, asf = None, lenient_frames = false,
        store_positions = false))]
    #[allow(clippy::too_many_arguments)]
    fn import_files(
        &self,
        py: Python<'_>,
        paths: Vec<PathBuf>,
        name: Option<String>,
        skip_existing: bool,
        replace: bool,
        keep_going: bool,
        fps: Option<f64>,
        asf: Option<PathBuf>,
        lenient_frames: bool,
        store_positions: bool,
    ) -> PyResult<Vec<String>> {
        if fps.is_some_and(|f| !(f.is_finite() && f > 0.0)) {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "fps must be a positive number",
            ));
        }
        let options = LoadOptions {
            bvh: BvhOptions {
                lenient_frame_count: lenient_frames,
            },
            asf,
            fps,
        };
        let on_existing = match (skip_existing, replace) {
            (true, _) => OnExisting::Skip,
            (false, true) => OnExisting::Replace,
            (false, false) => OnExisting::Refuse,
        };
        let (names, failures) = cancellable(py, &self.db, || {
            let files = mocapdb_engine::formats::motion_files(&paths)?;
            let plan = self.db.plan_files(&files, name.as_deref(), on_existing)?;
            // The readers' warnings (AMC's assumed rate) are not raised here, as before.
            let read = load_named(&plan.files, &options, name.as_deref(), keep_going)?;
            let failures: Vec<String> = read
                .failed
                .iter()
                .map(|(f, e)| format!("{}: {e}", f.display()))
                .collect();
            let motions = read.motions;
            if store_positions {
                self.db.store_space(FeatureSpace::Positions)?;
            }
            let import = ImportOptions { replace };
            let names = motions.iter().map(|m| m.name().to_string()).collect();
            // A first batch spread over all the motions: a new family's projection is
            // fitted on it (mocapdb::database::import_order).
            let ordered = import_order::for_import(motions, |_| 1, IMPORT_BATCH_MOTIONS as u64);
            let batches = ordered.chunks(IMPORT_BATCH_MOTIONS).map(|c| Ok(c.to_vec()));
            self.db.import_batches_with(batches, import, |_| {})?;
            Ok((names, failures))
        })?;
        if !failures.is_empty() {
            let warn = py.import("warnings")?;
            for f in failures {
                warn.call_method1("warn", (format!("skipped (keep_going): {f}"),))?;
            }
        }
        Ok(names)
    }

    /// Runs statements of the query language (`;`-separated) and returns one result per
    /// statement: a `ResultSet` for MATCH, a list of dicts for SHOW MOTIONS, else the text
    /// the shell would print.
    fn execute(&self, py: Python<'_>, statements: &str) -> PyResult<Vec<Py<PyAny>>> {
        let outputs = self.run(py, statements)?;
        outputs.into_iter().map(|o| output(py, o)).collect()
    }

    /// Runs one MATCH and returns its `ResultSet`.
    fn query(&self, py: Python<'_>, statement: &str) -> PyResult<ResultSet> {
        match self.run(py, statement)?.into_iter().last() {
            Some(Output::Matches { set, result }) => Ok(ResultSet::of(set, &result)),
            _ => Err(QueryError::new_err(
                "query() runs a MATCH; use execute() for other statements",
            )),
        }
    }

    /// Every motion's name, sorted.
    fn names(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        py.detach(|| self.db.names()).map_err(py_err)
    }

    /// A stored motion: its skeleton, frame rate and curves.
    fn motion(&self, py: Python<'_>, name: &str) -> PyResult<Motion> {
        let m = py.detach(|| self.db.load(name)).map_err(py_err)?;
        let m = m.ok_or_else(|| Error::new_err(format!("no motion '{name}' in the database")))?;
        Ok(Motion {
            db: self.db.clone(),
            motion: m,
            stored: true,
            curves: Default::default(),
        })
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&self, _args: &Bound<'_, pyo3::types::PyTuple>) -> bool {
        false
    }

    fn __repr__(&self) -> String {
        format!(
            "<mocapdb.Database: {} motion(s)>",
            self.db.names().map_or(0, |n| n.len())
        )
    }
}

/// One statement's output as a Python object.
fn output(py: Python<'_>, o: Output) -> PyResult<Py<PyAny>> {
    Ok(match o {
        Output::Matches { set, result } => Py::new(py, ResultSet::of(set, &result))?.into_any(),
        Output::Motions(rows) => {
            let list = PyList::empty(py);
            for m in rows {
                let d = PyDict::new(py);
                d.set_item("name", m.name)?;
                d.set_item("frames", m.frames)?;
                d.set_item("fps", m.fps)?;
                d.set_item("skeleton", m.skeleton)?;
                d.set_item("tags", m.tags)?;
                match m.source {
                    Some(src) => {
                        let s = PyDict::new(py);
                        s.set_item("path", src.path)?;
                        s.set_item("sha256", src.sha256)?;
                        s.set_item("bytes", src.bytes)?;
                        d.set_item("source", s)?;
                    }
                    None => d.set_item("source", py.None())?,
                }
                list.append(d)?;
            }
            list.into_any().unbind()
        }
        Output::Explain(lines) | Output::Text(lines) => {
            lines.join("\n").into_pyobject(py)?.into_any().unbind()
        }
    })
}

/// One match of a MATCH.
#[pyclass(module = "mocapdb", get_all)]
#[derive(Clone)]
struct Match {
    /// The motion.
    motion: String,
    /// First frame, in the motion's own frames.
    start: usize,
    /// One past the last frame.
    end: usize,
    /// Frames.
    length: usize,
    /// Start in seconds.
    start_s: f64,
    /// End in seconds.
    end_s: f64,
    /// The measure's distance.
    distance: f64,
    /// The score (comparable across queries of one space).
    score: f64,
    /// `CLUSTER`: the cluster (0 holds the best match), else None.
    cluster: Option<usize>,
    /// `CLUSTER`: whether it is its cluster's medoid, else None.
    medoid: Option<bool>,
    /// Score per body part along the alignment, best agreeing first.
    parts: Vec<(String, f64)>,
    /// Score per joint, best agreeing first.
    joints: Vec<(String, f64)>,
}

impl Match {
    fn of(m: &Found) -> Match {
        Match {
            motion: m.motion.clone(),
            start: m.range.start,
            end: m.range.end,
            length: m.range.len(),
            start_s: m.range.start as f64 * m.frame_time,
            end_s: m.range.end as f64 * m.frame_time,
            distance: m.distance,
            score: m.score,
            cluster: m.cluster.map(|c| c.0),
            medoid: m.cluster.map(|c| c.1),
            parts: m.parts.clone(),
            joints: m.joints.clone(),
        }
    }
}

#[pymethods]
impl Match {
    fn __repr__(&self) -> String {
        format!(
            "<mocapdb.Match {}[{}:{}] score {:.4}>",
            self.motion, self.start, self.end, self.score
        )
    }
}

/// The answer of a MATCH: its matches, best first, and what the plan did.
#[pyclass(module = "mocapdb")]
struct ResultSet {
    /// The session's number of this set (`$n`).
    #[pyo3(get)]
    set: usize,
    /// What a score is, with its unit (the space's; LCSS: a share of frames).
    #[pyo3(get)]
    score_unit: String,
    matches: Vec<Match>,
    stats: Vec<(&'static str, f64)>,
    skipped: String,
}

impl ResultSet {
    fn of(set: usize, r: &mocapdb_engine::search::SearchResult) -> ResultSet {
        ResultSet {
            set,
            score_unit: r.score_unit(),
            matches: r.matches.iter().map(Match::of).collect(),
            stats: vec![
                ("motions", r.searched as f64),
                ("skipped", r.skipped as f64),
                ("candidates", r.stats.candidates as f64),
                ("lower_bounds", r.stats.lower_bounds as f64),
                ("exact", r.stats.exact as f64),
                ("pruned", r.stats.pruned()),
            ],
            skipped: r.skip_summary(),
        }
    }
}

#[pymethods]
impl ResultSet {
    /// The matches, best first.
    #[getter]
    fn matches(&self) -> Vec<Match> {
        self.matches.clone()
    }

    /// What the plan did: motions searched and skipped, candidates, bounds, exact
    /// distances, the share pruned; `skip_reasons` says why motions were skipped.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in &self.stats {
            d.set_item(*k, *v)?;
        }
        d.set_item("skip_reasons", &self.skipped)?;
        Ok(d)
    }

    /// The matches as a list of dicts (for `pandas.DataFrame`).
    fn to_records<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for (i, m) in self.matches.iter().enumerate() {
            let d = PyDict::new(py);
            d.set_item("rank", i + 1)?;
            d.set_item("motion", &m.motion)?;
            d.set_item("start", m.start)?;
            d.set_item("end", m.end)?;
            d.set_item("length", m.length)?;
            d.set_item("start_s", m.start_s)?;
            d.set_item("end_s", m.end_s)?;
            d.set_item("distance", m.distance)?;
            d.set_item("score", m.score)?;
            d.set_item("cluster", m.cluster)?;
            d.set_item("medoid", m.medoid)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The matches as a numpy structured array: fields rank, motion (str), start, end,
    /// length, start_s, end_s, distance, score, cluster and medoid (-1 without CLUSTER).
    fn to_numpy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let width = self
            .matches
            .iter()
            .map(|m| m.motion.chars().count())
            .max()
            .unwrap_or(1);
        let rows = PyList::empty(py);
        for (i, m) in self.matches.iter().enumerate() {
            let row = (
                i + 1,
                m.motion.as_str(),
                m.start,
                m.end,
                m.length,
                m.start_s,
                m.end_s,
                m.distance,
                m.score,
                m.cluster.map_or(-1, |c| c as i64),
                m.medoid.map_or(-1, i64::from),
            );
            rows.append(row)?;
        }
        let text = format!("U{}", width.max(1));
        let fields = [
            ("rank", "i8"),
            ("motion", text.as_str()),
            ("start", "i8"),
            ("end", "i8"),
            ("length", "i8"),
            ("start_s", "f8"),
            ("end_s", "f8"),
            ("distance", "f8"),
            ("score", "f8"),
            ("cluster", "i8"),
            ("medoid", "i8"),
        ];
        let kwargs = PyDict::new(py);
        kwargs.set_item("dtype", PyList::new(py, fields)?)?;
        py.import("numpy")?
            .call_method("array", (rows,), Some(&kwargs))
    }

    fn __len__(&self) -> usize {
        self.matches.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "<mocapdb.ResultSet ${}: {} match(es)>",
            self.set,
            self.matches.len()
        )
    }
}

/// A stored motion.
#[pyclass(module = "mocapdb")]
struct Motion {
    db: MotionDb,
    motion: mocapdb_engine::Motion,
    /// True if it is a stored motion as stored (its features are read from the file); a
    /// clip's are derived.
    stored: bool,
    /// `curves`, made on first access.
    curves: std::sync::OnceLock<Py<PyAny>>,
}

#[pymethods]
impl Motion {
    /// Its name.
    #[getter]
    fn name(&self) -> String {
        self.motion.name().to_string()
    }

    /// Frames per second.
    #[getter]
    fn fps(&self) -> f64 {
        self.motion.fps()
    }

    /// Frames.
    #[getter]
    fn frame_count(&self) -> usize {
        self.motion.frame_count()
    }

    /// Joint names, in file order.
    #[getter]
    fn joints(&self) -> Vec<String> {
        let s = self.motion.skeleton();
        s.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// Each joint's parent index (None for a root).
    #[getter]
    fn parents(&self) -> Vec<Option<usize>> {
        let s = self.motion.skeleton();
        s.joints().iter().map(|j| j.parent).collect()
    }

    /// Each joint's rest offset from its parent.
    #[getter]
    fn offsets(&self) -> Vec<[f64; 3]> {
        let s = self.motion.skeleton();
        s.joints().iter().map(|j| j.offset).collect()
    }

    /// Channel names (`Joint.Zrotation`), in file order: the columns of `curves`.
    #[getter]
    fn channels(&self) -> Vec<String> {
        let s = self.motion.skeleton();
        (0..s.channel_count()).map(|c| s.channel_name(c)).collect()
    }

    /// Every channel's values as a read-only float32 array of frames x channels. The first
    /// access copies the curves once into numpy; every later access returns the same array
    /// (`curves.copy()` gives one to change; edits go through `EDIT` statements).
    #[getter]
    fn curves<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        if let Some(a) = self.curves.get() {
            return Ok(a.bind(py).clone());
        }
        let m = &self.motion;
        let (frames, channels) = (m.frame_count(), m.skeleton().channel_count());
        let a = frame_major(py, m.curves(), frames, channels)?;
        a.getattr("flags")?.setattr("writeable", false)?;
        Ok(self
            .curves
            .get_or_init(|| a.clone().unbind())
            .bind(py)
            .clone())
    }

    /// Frames `[start, end)` of the motion as a new (unstored) motion named
    /// `name[start:end]`.
    fn clip(&self, start: usize, end: usize) -> PyResult<Motion> {
        let range = mocapdb_engine::FrameRange::new(start, end, self.motion.frame_count())
            .map_err(py_err)?;
        let name = format!("{}[{start}:{end}]", self.motion.name());
        Ok(Motion {
            db: self.db.clone(),
            motion: self.motion.slice(range, name).map_err(py_err)?,
            stored: false,
            curves: Default::default(),
        })
    }

    /// One feature space (`angles`, `rotations`, `positions`, `body`) as `(column names,
    /// float32 array of rows x columns)`; `body` rows are at 30 fps.
    fn features<'py>(
        &self,
        py: Python<'py>,
        space: &str,
    ) -> PyResult<(Vec<String>, Bound<'py, PyAny>)> {
        let s = FeatureSpace::parse(space).ok_or_else(|| {
            Error::new_err(format!(
                "unknown feature space '{space}' (angles, rotations, positions, body)"
            ))
        })?;
        let name = self.motion.name().to_string();
        let f = if self.stored {
            py.detach(|| self.db.load_features(&name))
                .map_err(py_err)?
                .ok_or_else(|| Error::new_err(format!("no motion '{name}' in the database")))?
        } else {
            let maps = self.db.skeleton_maps().map_err(py_err)?;
            let overrides = maps.overrides(self.motion.skeleton());
            py.detach(|| mocapdb_engine::MotionFeatures::compute_with(&self.motion, &overrides))
        };
        let x = f.get(s);
        let names = x.columns().iter().map(|c| c.name.clone()).collect();
        let array = frame_major(py, x.data(), x.frame_count(), x.columns().len())?;
        Ok((names, array))
    }

    fn __repr__(&self) -> String {
        format!(
            "<mocapdb.Motion {}: {} frames at {:.3} fps>",
            self.motion.name(),
            self.motion.frame_count(),
            self.motion.fps()
        )
    }
}

/// Column-major values (`columns` runs of `frames`) as a frames x columns float32 array: one
/// copy into a channels x frames array, returned transposed (a Fortran-ordered view, so no
/// second pass reorders it; `numpy.ascontiguousarray` makes a row-major copy if needed).
fn frame_major<'py>(
    py: Python<'py>,
    data: &[f32],
    frames: usize,
    columns: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let by_column = PyArray1::from_slice(py, data).reshape([columns, frames])?;
    by_column.getattr("T")
}

/// mocapdb: find every similar occurrence of a motion-capture clip, and edit them all at once.
#[pymodule]
fn mocapdb(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(open, m)?)?;
    m.add_function(wrap_pyfunction!(create, m)?)?;
    m.add_function(wrap_pyfunction!(in_memory, m)?)?;
    m.add_class::<Database>()?;
    m.add_class::<ResultSet>()?;
    m.add_class::<Match>()?;
    m.add_class::<Motion>()?;
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("QueryError", py.get_type::<QueryError>())?;
    m.add("DatabaseError", py.get_type::<DatabaseError>())?;
    Ok(())
}
