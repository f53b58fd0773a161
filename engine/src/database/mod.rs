//! Motions stored in a mocapdb database file.
//!
//! Each motion is one catalog record of the storage crate. Its data is a binary document
//! (`record.rs`: format version, frame time, frame count, the skeleton, the body frame and
//! the stored feature columns; JSON before version 3), and it owns the `f32` blob of its
//! channel curves (channel-major, as in [`Motion`]) plus one blob per stored feature space (`rotations`, and `positions` if the
//! database's [`Config`] asks for it; `angles` are the channels themselves). Stored features
//! are derived once at import; the others are derived from the curves when a query needs
//! them. An import, delete or rename is one transaction: after a crash it happened
//! entirely or not at all.
//!
//! ```
//! use mocapdb::{database::MotionDb, synthetic};
//! let db = MotionDb::in_memory().unwrap();
//! let take = synthetic::generate(&synthetic::Config { seconds: 2.0, ..Default::default() });
//! db.insert(&take.motion).unwrap();
//! let back = db.load("synthetic").unwrap().unwrap();
//! assert_eq!(back, take.motion);
//! ```

pub mod family;
pub mod files;
pub mod history;
pub mod import;
pub mod import_order;
pub mod motion_index;
pub(crate) mod record;
pub mod scratch;
pub mod skeletons;
pub mod sources;
pub mod summary;
pub mod tags;
pub mod values;

use crate::error::{Error, Result};
use crate::features::{
    BodyFrame, FeatureColumn, FeatureMatrix, FeatureSpace, MotionFeatures, Spatial,
};
use crate::matching::segment::Segments;
use crate::model::motion::Motion;
use crate::model::skeleton::{ChannelKind, Joint, Skeleton};
use mocapdb_storage::{Database, MemBackend, Record};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

use crate::database::family::{Family, FamilyCache};
pub use crate::database::record::RECORD_VERSION;
use crate::database::record::{
    StoredColumn, StoredFeatures, StoredJoint, StoredKeys, StoredMbrs, StoredMotion, StoredSource,
};
use crate::database::scratch::Scratch;
use crate::database::summary::{SpaceSummary, Summary};
use crate::features::canonical::SkeletonMaps;
use std::sync::Arc;

/// Database-wide settings, kept in the catalog under [`CONFIG_RECORD`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Segment length `m` of the MBR index, in frames.
    pub segment_frames: usize,
    /// The feature spaces stored and indexed with each motion written from now on: the
    /// default space `rotations` and the cross-skeleton `body` (new databases), plus
    /// `positions` if asked for. A query on a space a record
    /// does not store derives it from the motion's curves and bounds it from the series it
    /// builds (see docs/design.md 9.7). Settings stored before this field read as
    /// `rotations` and `positions`, what those builds stored.
    #[serde(default = "both_spaces")]
    pub stored_spaces: Vec<FeatureSpace>,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            segment_frames: crate::matching::segment::DEFAULT_SEGMENT_FRAMES,
            stored_spaces: vec![FeatureSpace::Rotations, FeatureSpace::Body],
        }
    }
}

fn both_spaces() -> Vec<FeatureSpace> {
    vec![FeatureSpace::Rotations, FeatureSpace::Positions]
}

/// Catalog name of the settings record. Motion names never start with a NUL.
pub const CONFIG_RECORD: &str = "\0config";

/// Catalog name of the `MAP JOINT` corrections of every skeleton
/// ([`crate::features::canonical::SkeletonMaps`], JSON).
pub const MAPS_RECORD: &str = "\0skeleton-maps";

/// The `MAP JOINT` overrides of `motion`'s skeleton in snapshot `r`.
pub(crate) fn overrides_in(
    r: &mocapdb_storage::ReadTxn,
    motion: &Motion,
) -> Result<Vec<(crate::model::skeleton::JointId, usize)>> {
    Ok(maps_in(r)?.overrides(motion.skeleton()))
}

/// Every skeleton's `MAP JOINT` corrections in snapshot `r`.
pub(crate) fn maps_in(r: &mocapdb_storage::ReadTxn) -> Result<SkeletonMaps> {
    maps_of(r.get_record(MAPS_RECORD)?)
}

/// `derived`, made under `maps`, or the motions derived again if a `MAP JOINT` committed
/// since `maps` were read (by another process) changed what `body` must hold: checked
/// under write transaction `w`, so what is written matches the corrections it commits with.
pub(crate) fn derived_under(
    w: &mocapdb_storage::WriteTxn,
    motions: &[Motion],
    config: &Config,
    maps: &SkeletonMaps,
    derived: Vec<Derived>,
) -> Result<Vec<Derived>> {
    let now = maps_of(w.get_record(MAPS_RECORD)?)?;
    Ok(if now == *maps {
        derived
    } else {
        derive(motions, config, &now)
    })
}

/// The skeleton maps in a maps record (none if there is no record).
pub(crate) fn maps_of(rec: Option<Record>) -> Result<SkeletonMaps> {
    match rec {
        None => Ok(SkeletonMaps::default()),
        Some(r) => serde_json::from_slice(&r.data)
            .map_err(|e| bad(MAPS_RECORD, format!("skeleton maps do not decode: {e}"))),
    }
}

impl StoredMotion {
    /// True if `column` (`Joint.component`) names one of the record's joints.
    pub(crate) fn has_joint_of(&self, column: &str) -> bool {
        self.joints.iter().any(|j| {
            column
                .strip_prefix(j.name.as_str())
                .is_some_and(|rest| rest.starts_with('.'))
        })
    }
}

/// How [`MotionDb::import_batches_with`] treats names already in the database.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ImportOptions {
    /// Replace a motion of the same name (its edit history stays, and UNDO of an edit of the
    /// old motion then refuses: the motion changed since). Otherwise such a name is an error.
    pub replace: bool,
}

/// A database of motions.
#[derive(Debug, Clone)]
pub struct MotionDb {
    db: Database,
    /// Every motion record decoded so far, by reference (see [`MotionDb::decoded`]).
    pub(crate) records: DecodedCache,
    /// Every family read so far.
    pub(crate) families: FamilyCache,
    /// What the layers above keep between queries (the search's targets, the planner's
    /// statistics), dropped before every write.
    pub(crate) scratch: Scratch,
    /// Bytes the layers above may keep in `scratch` between queries (see
    /// [`MotionDb::set_scratch_budget`]).
    pub(crate) scratch_budget: Arc<std::sync::atomic::AtomicUsize>,
    /// Set to cancel the running statement (see [`MotionDb::interrupt_flag`]).
    interrupt: Arc<std::sync::atomic::AtomicBool>,
}

impl MotionDb {
    /// Creates a new database file.
    pub fn create(path: &Path) -> Result<MotionDb> {
        Ok(MotionDb::from_storage(Database::create(path)?))
    }

    /// Opens an existing database file for reading and writing. Other handles, in this
    /// process or others, may have it open too: readers never wait, and writes take turns
    /// (see [`MotionDb::set_lock_timeout`]). What a killed compaction left beside the file
    /// is removed.
    pub fn open(path: &Path) -> Result<MotionDb> {
        let db = Database::open(path)?;
        // Registered, so no compaction runs (it would have kept this handle out). A scratch
        // file that cannot be removed only wastes space; the next compaction replaces it.
        let _ = files::remove_stale_scratch(path);
        Ok(MotionDb::from_storage(db))
    }

    /// Opens a database file, creating it if it does not exist.
    pub fn open_or_create(path: &Path) -> Result<MotionDb> {
        Ok(MotionDb::from_storage(Database::open_or_create(path)?))
    }

    /// Opens a database file read-only: it reads beside a writer in another process, and
    /// works on read-only files and file systems. Writes fail with a clear error.
    pub fn open_read_only(path: &Path) -> Result<MotionDb> {
        Ok(MotionDb::from_storage(Database::open_read_only(path)?))
    }

    /// Opens an existing file for writing, or read-only where the file or its file system
    /// refuses writes (permission, read-only mount); creates it when it does not exist. What
    /// the command line opens: a handle is a reader until a statement writes.
    pub fn open_as_allowed(path: &Path) -> Result<MotionDb> {
        if !path.exists() {
            return MotionDb::open_or_create(path);
        }
        match MotionDb::open(path) {
            Ok(db) => Ok(db),
            Err(crate::Error::Storage(mocapdb_storage::Error::Io { source, .. }))
                if matches!(
                    source.kind(),
                    std::io::ErrorKind::PermissionDenied | std::io::ErrorKind::ReadOnlyFilesystem
                ) =>
            {
                MotionDb::open_read_only(path)
            }
            Err(e) => Err(e),
        }
    }

    /// Sets how long a write waits while another process writes before it fails (10 s by
    /// default; 0 fails at once).
    pub fn set_lock_timeout(&self, timeout: std::time::Duration) {
        self.db.set_lock_timeout(timeout);
    }

    /// A database in memory (tests, demos).
    pub fn in_memory() -> Result<MotionDb> {
        Ok(MotionDb::from_storage(Database::create_with(Box::new(
            MemBackend::new(),
        ))?))
    }

    /// Wraps an open storage database.
    pub fn from_storage(db: Database) -> MotionDb {
        MotionDb {
            db,
            records: Default::default(),
            families: Default::default(),
            scratch: Default::default(),
            scratch_budget: Arc::new(std::sync::atomic::AtomicUsize::new(default_scratch_budget())),
            interrupt: Arc::default(),
        }
    }

    /// The same database, cancelled through `flag` (one flag can serve every handle of a
    /// program: its Ctrl-C handler sets it).
    pub fn with_interrupt(mut self, flag: Arc<std::sync::atomic::AtomicBool>) -> MotionDb {
        self.interrupt = flag;
        self
    }

    /// The flag that cancels the running statement: set it (from a Ctrl-C handler, another
    /// thread) and searches stop at their next step, imports before their next batch (what
    /// they staged is deleted), with [`Error::Cancelled`]; nothing is written. Clear it
    /// before the next statement.
    pub fn interrupt_flag(&self) -> Arc<std::sync::atomic::AtomicBool> {
        self.interrupt.clone()
    }

    /// True once the interrupt flag is set.
    pub fn interrupted(&self) -> bool {
        self.interrupt.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// [`Error::Cancelled`] once the interrupt flag is set.
    pub fn check_interrupt(&self) -> Result<()> {
        if self.interrupted() {
            return Err(Error::Cancelled);
        }
        Ok(())
    }

    /// Sets the bytes of weighted rows a search may keep for the next one (1 GiB by default,
    /// or `MOCAPDB_SEARCH_CACHE_MIB` mebibytes): past it, the next search reads from the file
    /// again, as a fresh process would. 0 keeps nothing.
    pub fn set_scratch_budget(&self, bytes: usize) {
        self.scratch_budget
            .store(bytes, std::sync::atomic::Ordering::Relaxed);
    }

    /// The budget of [`MotionDb::set_scratch_budget`].
    pub fn scratch_budget(&self) -> usize {
        self.scratch_budget
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The underlying storage database (for checks and statistics).
    pub fn storage(&self) -> &Database {
        &self.db
    }

    /// Begins the write transaction of every change this type makes. The scratch caches are
    /// dropped first: the search's hold a read snapshot (its rows are read in place), and a
    /// live snapshot keeps the pages later commits free from being reused. Writes made
    /// through [`MotionDb::storage`] directly grow the file instead until the next search.
    pub(crate) fn begin_write(&self) -> Result<mocapdb_storage::WriteTxn> {
        self.scratch.clear();
        Ok(self.db.begin_write()?)
    }

    /// Stores a motion under its name, with its derived features, in one transaction.
    pub fn insert(&self, motion: &Motion) -> Result<()> {
        self.insert_all(std::slice::from_ref(motion))
    }

    /// Stores several motions in one transaction: all of them or, on any error (a name taken
    /// or repeated, a failed write), none. Features and MBRs are derived in parallel.
    pub fn insert_all(&self, motions: &[Motion]) -> Result<()> {
        check_names(motions)?;
        let config = self.config()?;
        let maps = self.skeleton_maps()?;
        let derived = derive(motions, &config, &maps);
        // Names are checked to be motions' own, so no entries wait for a rename.
        self.write_batch(motions, derived, &config, &maps)?;
        Ok(())
    }

    /// Every skeleton's `MAP JOINT` corrections (see [`MAPS_RECORD`]).
    pub fn skeleton_maps(&self) -> Result<SkeletonMaps> {
        maps_in(&self.db.begin_read())
    }

    /// Imports a stream of motions in transactions of about `batch_frames` frames each, and
    /// returns the frames imported (see [`MotionDb::import_batches`]).
    pub fn import(
        &self,
        motions: impl IntoIterator<Item = Motion>,
        batch_frames: usize,
        progress: impl FnMut(usize) + Send,
    ) -> Result<usize> {
        let mut source = motions.into_iter();
        let batches = std::iter::from_fn(move || {
            let mut batch = Vec::new();
            let mut frames = 0;
            while frames < batch_frames.max(1) {
                let Some(m) = source.next() else { break };
                frames += m.frame_count();
                batch.push(m);
            }
            (!batch.is_empty()).then_some(Ok(batch))
        });
        self.import_batches(batches, progress)
    }

    /// Imports a stream of batches and returns the frames imported: all of them or, on any
    /// error and after a crash or SIGKILL at any moment, none. `progress` hears the running
    /// total after each batch is written. Three stages overlap: this thread pulls the next
    /// batch (which may parse files, in parallel) and derives its features (in parallel),
    /// while a writer thread writes and syncs the batch before it.
    ///
    /// Each batch commits under internal names of this import (`\0import/<handle>/name`,
    /// invisible to searches and kept out of the R-tree), so memory stays bounded by a
    /// batch; one last transaction renames them all into place, their keys entering the tree.
    /// On an error the staged records are deleted; after a crash they are left behind and the
    /// next import, or a compaction, deletes them (they carry the reader-table token of
    /// their handle, so an import still running elsewhere is left alone).
    pub fn import_batches(
        &self,
        batches: impl IntoIterator<Item = Result<Vec<Motion>>>,
        progress: impl FnMut(usize) + Send,
    ) -> Result<usize> {
        self.import_batches_with(batches, ImportOptions::default(), progress)
    }

    /// [`MotionDb::import_batches`] with options: `replace` lets a motion replace the one
    /// of its name, in the same last transaction (all or nothing still).
    pub fn import_batches_with(
        &self,
        batches: impl IntoIterator<Item = Result<Vec<Motion>>>,
        options: ImportOptions,
        progress: impl FnMut(usize) + Send,
    ) -> Result<usize> {
        import::remove_dead_stages(self)?;
        let stage = import::stage_prefix(self);
        let mut names = Vec::new();
        let staged = self.stage_batches(&stage, batches, options, progress, &mut names);
        let published = staged.and_then(|(done, entries)| {
            import::publish(self, &stage, &names, entries, options.replace).map(|()| done)
        });
        if published.is_err() {
            // What did not go in is taken out again; if that fails too, the next import
            // or compaction removes it.
            let _ = import::discard(self, &stage);
        }
        published
    }

    /// Writes the batches under `stage`-prefixed names, one transaction each; `names` gets
    /// each motion's own name and source. Returns the frames written and each motion's
    /// R-tree entries, in the order of `names`.
    fn stage_batches(
        &self,
        stage: &str,
        batches: impl IntoIterator<Item = Result<Vec<Motion>>>,
        options: ImportOptions,
        mut progress: impl FnMut(usize) + Send,
        names: &mut Vec<import::Staged>,
    ) -> Result<(usize, Vec<motion_index::Entries>)> {
        let config = self.config()?;
        let maps = self.skeleton_maps()?;
        let (config, maps) = (&config, &maps);
        std::thread::scope(|scope| {
            // Two batches may wait while the next is derived (memory holds at most four): the
            // writer's time per batch varies with the disk's writeback, and a deeper queue
            // keeps it busy through the slow ones.
            let (tx, rx) = std::sync::mpsc::sync_channel::<(Vec<Motion>, Vec<Derived>)>(2);
            let writer = scope.spawn(move || -> Result<(usize, Vec<_>)> {
                let (mut done, mut entries) = (0, Vec::new());
                for (batch, derived) in rx {
                    entries.extend(self.write_batch(&batch, derived, config, maps)?);
                    done += batch.iter().map(Motion::frame_count).sum::<usize>();
                    progress(done);
                }
                Ok((done, entries))
            });
            let produced = (|| {
                let r = self.db.try_begin_read()?;
                // The names of the batches before, to find a repeat among batches at once.
                let mut seen = std::collections::HashSet::new();
                for batch in batches {
                    self.check_interrupt()?;
                    let mut batch = batch?;
                    check_names(&batch)?;
                    for m in &mut batch {
                        let taken = !options.replace && r.get_record(m.name())?.is_some();
                        if taken || !seen.insert(m.name().to_string()) {
                            return Err(Error::MotionExists(m.name().to_string()));
                        }
                        names.push((m.name().to_string(), m.source().cloned()));
                        m.set_name(format!("{stage}{}", m.name()));
                    }
                    let derived = derive(&batch, config, maps);
                    if tx.send((batch, derived)).is_err() {
                        // The writer stopped on an error, which it returns.
                        break;
                    }
                }
                Ok(())
            })();
            drop(tx);
            // A panic in the writer is a bug: it goes on unwinding here.
            let done = writer
                .join()
                .unwrap_or_else(|p| std::panic::resume_unwind(p))?;
            produced.map(|()| done)
        })
    }

    /// Checks that every motion could be stored: no reserved name, no name repeated among
    /// them, none already in the database. An import of many files calls this first, so a
    /// clash found at the last file writes nothing.
    pub fn check_new(&self, motions: &[Motion]) -> Result<()> {
        check_names(motions)?;
        let r = self.db.begin_read();
        for m in motions {
            if r.get_record(m.name())?.is_some() {
                return Err(Error::MotionExists(m.name().to_string()));
            }
        }
        Ok(())
    }

    /// Writes motions and what [`derive`] made of them under `maps` in one transaction (see
    /// [`derived_under`]); returns the R-tree entries of those under internal names (see
    /// [`write_motions`]).
    fn write_batch(
        &self,
        motions: &[Motion],
        derived: Vec<Derived>,
        config: &Config,
        maps: &SkeletonMaps,
    ) -> Result<Vec<motion_index::Entries>> {
        let mut w = self.begin_write()?;
        let derived = derived_under(&w, motions, config, maps, derived)?;
        let staged = write_motions(&mut w, motions, &derived, config.segment_frames)?;
        w.commit()?;
        Ok(staged)
    }

    /// Every motion name, sorted.
    pub fn names(&self) -> Result<Vec<String>> {
        let mut names = self.db.begin_read().record_names()?;
        names.retain(|n| !n.starts_with('\0'));
        Ok(names)
    }

    /// The database's settings (the defaults if none were stored).
    pub fn config(&self) -> Result<Config> {
        let Some(rec) = self.db.begin_read().get_record(CONFIG_RECORD)? else {
            return Ok(Config::default());
        };
        let c: Config = serde_json::from_slice(&rec.data)
            .map_err(|e| bad(CONFIG_RECORD, format!("settings do not decode: {e}")))?;
        if c.segment_frames == 0 {
            return Err(bad(CONFIG_RECORD, "segment length 0".into()));
        }
        Ok(c)
    }

    /// Adds `space` to the spaces stored (and indexed) with every motion imported from now
    /// on (`mocapdb import --store-positions`); motions already stored keep theirs and
    /// derive it per query. A space already stored is left as it is.
    pub fn store_space(&self, space: FeatureSpace) -> Result<()> {
        let mut config = self.config()?;
        if config.stored_spaces.contains(&space) {
            return Ok(());
        }
        config.stored_spaces.push(space);
        self.set_config(&config)
    }

    /// Stores new settings. The segment length can change only while the database holds no
    /// motion: every stored MBR must share it.
    pub fn set_config(&self, config: &Config) -> Result<()> {
        if config.segment_frames == 0 || config.segment_frames > 4096 {
            return Err(Error::InvalidMotion(format!(
                "segment length must be 1-4096 frames, got {}",
                config.segment_frames
            )));
        }
        let spaces = &config.stored_spaces;
        let repeated = (1..spaces.len()).any(|i| spaces[..i].contains(&spaces[i]));
        if !spaces.contains(&FeatureSpace::Rotations)
            || spaces.contains(&FeatureSpace::Angles)
            || repeated
        {
            return Err(Error::InvalidMotion(format!(
                "stored spaces must be rotations, optionally with positions and body, each once; got {}",
                spaces
                    .iter()
                    .map(|s| s.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        if config.segment_frames != self.config()?.segment_frames && !self.names()?.is_empty() {
            return Err(Error::InvalidMotion(
                "the segment length can only change while the database is empty".into(),
            ));
        }
        let data = serde_json::to_vec(config)
            .map_err(|e| Error::InvalidMotion(format!("cannot encode settings: {e}")))?;
        let mut w = self.begin_write()?;
        w.put_record(
            CONFIG_RECORD,
            &Record {
                data,
                blobs: Vec::new(),
            },
        )?;
        w.commit()?;
        Ok(())
    }

    /// Deletes a motion and everything it owns.
    pub fn delete(&self, name: &str) -> Result<()> {
        reserved(name)?;
        let mut w = self.begin_write()?;
        delete_all(&mut w, &[name.to_string()])?;
        w.commit()?;
        Ok(())
    }

    /// The stored motions whose names `glob` matches (`*`, `?`), sorted.
    pub fn names_matching(&self, glob: &str) -> Result<Vec<String>> {
        let mut names = self.names()?;
        names.retain(|n| crate::model::glob::matches(glob, n));
        Ok(names)
    }

    /// [`MotionDb::names_matching`], an error if the glob matches nothing (a typo should not
    /// look like success).
    pub(crate) fn names_matching_some(&self, glob: &str) -> Result<Vec<String>> {
        let names = self.names_matching(glob)?;
        if names.is_empty() {
            return Err(Error::Request(format!("no motion matches '{glob}'")));
        }
        Ok(names)
    }

    /// Deletes every motion whose name `glob` matches, in one transaction (all or none), and
    /// returns their names; a glob that matches nothing is an error.
    pub fn delete_matching(&self, glob: &str) -> Result<Vec<String>> {
        let names = self.names_matching_some(glob)?;
        let mut w = self.begin_write()?;
        delete_all(&mut w, &names)?;
        w.commit()?;
        Ok(names)
    }

    /// Renames a motion.
    pub fn rename(&self, from: &str, to: &str) -> Result<()> {
        reserved(from)?;
        reserved(to)?;
        let mut w = self.begin_write()?;
        motion_index::rename(&mut w, from, to).map_err(|e| match e {
            Error::Storage(mocapdb_storage::Error::NameExists(n)) => Error::MotionExists(n),
            Error::Storage(e) => not_found(e, from),
            e => e,
        })?;
        tags::rename(&mut w, from, to)?;
        sources::rename(&mut w, from, to)?;
        w.commit()?;
        Ok(())
    }

    pub(crate) fn record(
        &self,
        name: &str,
    ) -> Result<Option<(mocapdb_storage::ReadTxn, Record, StoredMotion)>> {
        let r = self.db.begin_read();
        Ok(record_in(&r, name)?.map(|(rec, doc)| (r, rec, doc)))
    }

    /// Loads a motion, or `None` if there is none by that name (the database's internal
    /// records, whose names start with a NUL, are not motions).
    pub fn load(&self, name: &str) -> Result<Option<Motion>> {
        if name.starts_with('\0') {
            return Ok(None);
        }
        let Some((r, rec, doc)) = self.record(name)? else {
            return Ok(None);
        };
        Ok(Some(motion_of(name, &r, &rec, &doc)?))
    }

    /// Loads a motion's stored features (the `angles` space is rebuilt from its channels).
    pub fn load_features(&self, name: &str) -> Result<Option<MotionFeatures>> {
        Ok(self.load_both(name)?.map(|(_, f)| f))
    }

    /// A motion and its features, from one read of its record.
    fn load_both(&self, name: &str) -> Result<Option<(Motion, MotionFeatures)>> {
        if name.starts_with('\0') {
            return Ok(None);
        }
        let Some((r, rec, doc)) = self.record(name)? else {
            return Ok(None);
        };
        let motion = motion_of(name, &r, &rec, &doc)?;
        let features = features_of(name, &r, &rec, &doc, &motion)?;
        Ok(Some((motion, features)))
    }
}

/// Frames per transaction of a file import (`mocapdb import`, `IMPORT`): large enough that
/// the two syncs of a commit are a small part of its time, small enough that a failed batch
/// loses little work (the batches before it stay committed).
pub const IMPORT_BATCH_FRAMES: usize = 50_000;

/// 1 GiB, or `MOCAPDB_SEARCH_CACHE_MIB` mebibytes.
fn default_scratch_budget() -> usize {
    std::env::var("MOCAPDB_SEARCH_CACHE_MIB")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .map_or(1 << 30, |m| m.saturating_mul(1 << 20))
}

/// Refuses reserved names, names repeated within one batch and motions without frames.
fn check_names(motions: &[Motion]) -> Result<()> {
    for (i, m) in motions.iter().enumerate() {
        if m.name().starts_with('\0') {
            return Err(Error::InvalidMotion(
                "a motion name cannot start with a NUL character".into(),
            ));
        }
        if motions[..i].iter().any(|o| o.name() == m.name()) {
            return Err(Error::MotionExists(m.name().to_string()));
        }
        if m.frame_count() == 0 {
            return Err(Error::InvalidMotion(format!(
                "motion '{}' has no frames: there is nothing to match or edit",
                m.name()
            )));
        }
    }
    Ok(())
}

/// A motion's derived features and the MBRs of each space `config` stores, in storage order.
pub(crate) type Derived = (Spatial, Vec<(FeatureSpace, Segments)>);

/// Each motion's features and the MBRs of the spaces `config` stores, derived in parallel,
/// `body` with each skeleton's `maps`.
pub(crate) fn derive(motions: &[Motion], config: &Config, maps: &SkeletonMaps) -> Vec<Derived> {
    use rayon::prelude::*;
    let positions = config.stored_spaces.contains(&FeatureSpace::Positions);
    motions
        .par_iter()
        .map(|m| {
            let f = Spatial::compute_with(m, &maps.overrides(m.skeleton()), positions);
            let segs = config
                .stored_spaces
                .iter()
                .filter_map(|&space| {
                    let x = f.get(space)?;
                    let cols: Vec<&[f32]> = (0..x.columns().len()).map(|c| x.column(c)).collect();
                    Some((space, Segments::of_columns(&cols, config.segment_frames)))
                })
                .collect();
            (f, segs)
        })
        .collect()
}

/// Writes motions and what [`derive`] made of them into `w`: each motion's record, curves,
/// features, MBRs and index keys, its summary beside its name, and its keys into the R-tree.
/// The families of new column lists are created first (their projections fitted on this
/// batch), then every motion's keys are computed in parallel. An internal record's keys stay
/// out of the tree: they are returned instead, one list per such motion in order, for the
/// rename that will make it visible (an import's publish).
pub(crate) fn write_motions(
    w: &mut mocapdb_storage::WriteTxn,
    motions: &[Motion],
    derived: &[Derived],
    segment_frames: usize,
) -> Result<Vec<motion_index::Entries>> {
    let matrices: Vec<Vec<&FeatureMatrix>> = derived
        .iter()
        .map(|(f, segs)| segs.iter().filter_map(|(s, _)| f.get(*s)).collect())
        .collect();
    let families = family::assign(w, motions, &matrices)?;
    // On this thread, not the rayon pool: an import's writer calls this while the pool
    // parses and derives the next batch, and a parallel step here waited behind all of that
    // (100-440 ms a batch for 20 ms of work), which made the writer the import's bottleneck.
    let keys: Vec<Vec<Vec<f32>>> = matrices
        .iter()
        .zip(&families)
        .map(|(spaces, fams)| {
            spaces
                .iter()
                .zip(fams)
                .map(|(m, f)| motion_keys(m, f, segment_frames))
                .collect()
        })
        .collect();
    let mut entries = Vec::new();
    let mut staged = Vec::new();
    for (i, motion) in motions.iter().enumerate() {
        let (features, segs) = &derived[i];
        let motion_entries = write_motion(
            w,
            motion,
            features,
            segs,
            &families[i],
            &keys[i],
            segment_frames,
        )?;
        // An internal record's keys stay out of the tree (a staged import's, until it is
        // renamed into place).
        if motion_index::visible(motion.name()) {
            entries.extend(motion_entries);
        } else {
            staged.push(motion_entries);
        }
    }
    if !entries.is_empty() {
        w.rtree_insert_many(entries)?;
    }
    let visible = motions.iter().filter(|m| motion_index::visible(m.name()));
    sources::written(w, visible.map(|m| (m.name(), m.source())))?;
    Ok(staged)
}

/// Every superblock's R-tree key of a stored space (see [`crate::matching::index_keys`]).
pub(crate) fn motion_keys(m: &FeatureMatrix, family: &Family, segment_frames: usize) -> Vec<f32> {
    let projected = family.projection.project(m.data(), m.frame_count());
    crate::matching::index_keys::superblock_keys(
        family.id,
        &projected,
        family.projection.dims(),
        segment_frames,
    )
}

/// Writes one motion's record, curves, features, MBRs and keys into `w`, with its summary;
/// returns its R-tree entries (the caller inserts them). `families[k]` and `keys[k]` belong
/// to the `k`-th stored space of `segs`.
fn write_motion(
    w: &mut mocapdb_storage::WriteTxn,
    motion: &Motion,
    features: &Spatial,
    segs: &[(FeatureSpace, Segments)],
    families: &[Arc<Family>],
    keys: &[Vec<f32>],
    segment_frames: usize,
) -> Result<Vec<(mocapdb_storage::Rect, mocapdb_storage::Payload)>> {
    if w.get_record(motion.name())?.is_some() {
        return Err(Error::MotionExists(motion.name().to_string()));
    }
    let s = motion.skeleton();
    let mut blobs = Vec::with_capacity(7);
    blobs.push(w.write_f32_blob(motion.curves())?);
    let mut stored_features = Vec::new();
    let mut spaces = Vec::new();
    let stored = segs
        .iter()
        .filter_map(|(space, seg)| Some((*space, seg, features.get(*space)?)));
    for (k, (space, seg, m)) in stored.enumerate() {
        let mut bounds = seg.all_lo().to_vec();
        bounds.extend_from_slice(seg.all_hi());
        let mbrs = StoredMbrs {
            segment_frames,
            blob: blobs.len(),
        };
        blobs.push(w.write_f32_blob(&bounds)?);
        let values_at = blobs.len();
        let encoded = values::encode(m.data(), values::preferred(space));
        let encoding = encoded.encoding();
        blobs.push(encoded.write(w)?);
        let family = families.get(k);
        let key = match (family, keys.get(k)) {
            (Some(f), Some(kv)) => {
                blobs.push(w.write_f32_blob(kv)?);
                Some(StoredKeys {
                    family: f.id,
                    blob: blobs.len() - 1,
                })
            }
            _ => None,
        };
        spaces.push(SpaceSummary {
            space,
            family: family.map(|f| f.id),
            values: blobs[values_at],
            mbrs: Some(blobs[mbrs.blob]),
            keyed: key.is_some(),
            encoding,
        });
        stored_features.push(StoredFeatures {
            mbrs: Some(mbrs),
            space: space.name().to_string(),
            columns: m
                .columns()
                .iter()
                .map(|c| StoredColumn {
                    name: c.name.clone(),
                    joint: c.joint,
                    rotation: c.rotation,
                    velocity: c.velocity,
                })
                .collect(),
            blob: values_at,
            keys: key,
            encoding,
        });
    }
    let body = &features.body;
    let doc = StoredMotion {
        version: RECORD_VERSION,
        frame_time: motion.frame_time(),
        frames: motion.frame_count(),
        joints: s
            .joints()
            .iter()
            .map(|j| StoredJoint {
                name: j.name.clone(),
                parent: j.parent,
                offset: j.offset,
                channels: j
                    .channels
                    .iter()
                    .map(|c| c.bvh_name().to_string())
                    .collect(),
                end_site: j.end_site,
            })
            .collect(),
        pelvis: body.pelvis,
        across: body.across,
        floor: body.floor,
        height: body.height,
        features: stored_features,
        curves: Some(0),
        source: motion.source().map(|src| StoredSource {
            path: src.path.clone(),
            sha256: src.sha256.clone(),
            bytes: src.bytes,
        }),
    };
    let data = crate::database::record::encode(&doc).ok_or_else(|| {
        Error::InvalidMotion(format!(
            "cannot encode '{}': a count or index is past the record format's u32 fields",
            motion.name()
        ))
    })?;
    let summary = Summary {
        frames: motion.frame_count(),
        frame_time: motion.frame_time(),
        spaces,
    };
    let at = w.put_record_with(motion.name(), &Record { data, blobs }, &summary.encode())?;
    let mut entries = Vec::new();
    for (sp, kv) in summary.spaces.iter().zip(keys) {
        if sp.keyed {
            entries.extend(motion_index::entries(motion.name(), at.blob, sp.space, kv)?);
        }
    }
    Ok(entries)
}

/// The summary of a motion's record (what [`write_motions`] keeps beside its name).
pub(crate) fn summary_of(name: &str, rec: &Record, doc: &StoredMotion) -> Result<Summary> {
    let blob = |i: usize| {
        rec.blobs
            .get(i)
            .copied()
            .ok_or_else(|| bad(name, "a feature space names a missing blob".into()))
    };
    let mut spaces = Vec::new();
    for f in &doc.features {
        let space = FeatureSpace::parse(&f.space)
            .ok_or_else(|| bad(name, format!("unknown feature space '{}'", f.space)))?;
        spaces.push(SpaceSummary {
            space,
            family: f.keys.as_ref().map(|k| k.family),
            values: blob(f.blob)?,
            mbrs: f.mbrs.as_ref().map(|mb| blob(mb.blob)).transpose()?,
            keyed: f.keys.is_some(),
            encoding: f.encoding,
        });
    }
    Ok(Summary {
        frames: doc.frames,
        frame_time: doc.frame_time,
        spaces,
    })
}

/// The motion a decoded record describes, with its curves read from their blobs.
pub(crate) fn motion_of(
    name: &str,
    r: &mocapdb_storage::ReadTxn,
    rec: &Record,
    doc: &StoredMotion,
) -> Result<Motion> {
    let mut m = stored_curves(name, r, rec, doc)?;
    m.set_source(doc.source.as_ref().map(StoredSource::to_source));
    Ok(m)
}

/// The skeleton a decoded record describes.
pub(crate) fn skeleton_of(name: &str, doc: &StoredMotion) -> Result<Skeleton> {
    let joints = doc
        .joints
        .iter()
        .map(|j| {
            let channels = j
                .channels
                .iter()
                .map(|c| {
                    ChannelKind::from_bvh_name(c)
                        .ok_or_else(|| bad(name, format!("unknown channel '{c}'")))
                })
                .collect::<Result<Vec<_>>>()?;
            Ok(Joint {
                name: j.name.clone(),
                parent: j.parent,
                offset: j.offset,
                channels,
                end_site: j.end_site,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Skeleton::new(joints)
}

/// The motion of a record without its source: skeleton, timing and curves.
fn stored_curves(
    name: &str,
    r: &mocapdb_storage::ReadTxn,
    rec: &Record,
    doc: &StoredMotion,
) -> Result<Motion> {
    let skeleton = skeleton_of(name, doc)?;
    let channels = skeleton.channel_count();
    if let Some(i) = doc.curves {
        let blob = *rec
            .blobs
            .get(i)
            .ok_or_else(|| bad(name, "missing curves blob".into()))?;
        let curves = r.blob_f32(blob)?;
        if Some(curves.len()) != channels.checked_mul(doc.frames) {
            return Err(bad(
                name,
                format!(
                    "{} curve values for {channels} channels x {} frames",
                    curves.len(),
                    doc.frames
                ),
            ));
        }
        return Motion::new(name, skeleton, doc.frame_time, doc.frames, curves.to_vec());
    }
    if rec.blobs.len() < channels {
        return Err(bad(
            name,
            format!("{} curve blobs for {channels} channels", rec.blobs.len()),
        ));
    }
    let mut curves = Vec::with_capacity(channels * doc.frames);
    for &b in &rec.blobs[..channels] {
        let curve = r.blob_f32(b)?;
        if curve.len() != doc.frames {
            return Err(bad(
                name,
                format!(
                    "a curve of {} frames in a motion of {}",
                    curve.len(),
                    doc.frames
                ),
            ));
        }
        curves.extend_from_slice(curve);
    }
    Motion::new(name, skeleton, doc.frame_time, doc.frames, curves)
}

/// The stored features of a decoded record (`angles` rebuilt from `motion`'s channels).
pub(crate) fn features_of(
    name: &str,
    r: &mocapdb_storage::ReadTxn,
    rec: &Record,
    doc: &StoredMotion,
    motion: &Motion,
) -> Result<MotionFeatures> {
    let mut spaces = Vec::new();
    for f in &doc.features {
        let space = FeatureSpace::parse(&f.space)
            .ok_or_else(|| bad(name, format!("unknown feature space '{}'", f.space)))?;
        if let Some(view) = SpaceView::of(name, r, rec, doc, space) {
            spaces.push(view.matrix()?);
        }
    }
    let take = |s: FeatureSpace, v: &mut Vec<FeatureMatrix>| {
        v.iter().position(|m| m.space() == s).map(|i| v.remove(i))
    };
    let (rotations, positions) = match (
        take(FeatureSpace::Rotations, &mut spaces),
        take(FeatureSpace::Positions, &mut spaces),
    ) {
        (Some(rot), Some(pos)) => (rot, pos),
        // A space the database was not set to store: derived from the curves, as at import.
        (rot, pos) => {
            let derived = Spatial::compute_with(motion, &[], pos.is_none());
            let pos = pos
                .or(derived.positions)
                .ok_or_else(|| bad(name, "positions were asked for and not derived".into()))?;
            (rot.unwrap_or(derived.rotations), pos)
        }
    };
    let body_space = match take(FeatureSpace::Body, &mut spaces) {
        Some(b) => b,
        None => Spatial::compute_with(motion, &overrides_in(r, motion)?, false).body_space,
    };
    let angles = MotionFeatures::compute_angles(motion);
    let body = BodyFrame {
        pelvis: doc.pelvis,
        across: doc.across,
        floor: doc.floor,
        height: doc.height,
    };
    Ok(MotionFeatures {
        body,
        angles,
        rotations,
        positions,
        body_space,
    })
}

/// One feature space of a decoded record's motion: the stored values where the record has
/// them, else derived from `motion` (`angles` always are).
pub(crate) fn space_of(
    name: &str,
    r: &mocapdb_storage::ReadTxn,
    rec: &Record,
    doc: &StoredMotion,
    motion: &Motion,
    space: FeatureSpace,
) -> Result<FeatureMatrix> {
    if space == FeatureSpace::Angles {
        return Ok(MotionFeatures::compute_angles(motion));
    }
    if let Some(view) = SpaceView::of(name, r, rec, doc, space) {
        return view.matrix();
    }
    let positions = space == FeatureSpace::Positions;
    let derived = Spatial::compute_with(motion, &overrides_in(r, motion)?, positions);
    Ok(match space {
        FeatureSpace::Positions => derived
            .positions
            .ok_or_else(|| bad(name, "positions were asked for and not derived".into()))?,
        FeatureSpace::Body => derived.body_space,
        _ => derived.rotations,
    })
}

/// The record of motion `name` in snapshot `r`, decoded, or `None` if there is none.
pub(crate) fn record_in(
    r: &mocapdb_storage::ReadTxn,
    name: &str,
) -> Result<Option<(Record, StoredMotion)>> {
    let Some(rec) = r.get_record(name)? else {
        return Ok(None);
    };
    let doc = document(name, &rec.data)?;
    Ok(Some((rec, doc)))
}

/// The document in motion `name`'s record bytes, of a version this build reads.
pub(crate) fn document(name: &str, data: &[u8]) -> Result<StoredMotion> {
    let doc = crate::database::record::decode(data)
        .map_err(|e| bad(name, format!("record does not decode: {}", e.0)))?;
    if doc.version > RECORD_VERSION {
        return Err(bad(
            name,
            format!(
                "record version {} is newer than this build ({RECORD_VERSION})",
                doc.version
            ),
        ));
    }
    Ok(doc)
}

/// A motion record's document as JSON, whichever encoding the record is stored in (binary
/// since record version 3, JSON before): for tools and tests that look inside a file. The
/// blob fields index the record's blob list.
///
/// ```
/// use mocapdb::{database::{MotionDb, record_json}, synthetic};
/// let db = MotionDb::in_memory().unwrap();
/// let take = synthetic::generate(&synthetic::Config { seconds: 1.0, ..Default::default() });
/// db.insert(&take.motion).unwrap();
/// let rec = db.storage().begin_read().get_record("synthetic").unwrap().unwrap();
/// let doc = record_json("synthetic", &rec.data).unwrap();
/// assert_eq!(doc["features"][0]["space"], "rotations");
/// ```
pub fn record_json(name: &str, data: &[u8]) -> Result<serde_json::Value> {
    serde_json::to_value(document(name, data)?)
        .map_err(|e| bad(name, format!("record does not print: {e}")))
}

/// A motion's record and its decoded document, shared by the searches that read it.
pub(crate) type Decoded = std::sync::Arc<(Record, StoredMotion)>;

/// Decoded records by reference, kept across searches and commits (see
/// [`MotionDb::decoded`]).
#[derive(Clone, Default)]
pub(crate) struct DecodedCache(
    std::sync::Arc<std::sync::Mutex<HashMap<mocapdb_storage::RecordRef, Decoded>>>,
);

impl DecodedCache {
    /// Forgets every record but those of `keep` (a snapshot's): equal references are equal
    /// records in every snapshot, so what a newer snapshot still has stays valid.
    pub(crate) fn retain(&self, keep: &std::collections::HashSet<mocapdb_storage::RecordRef>) {
        let mut m = self.0.lock().unwrap_or_else(|p| p.into_inner());
        m.retain(|k, _| keep.contains(k));
    }
}

impl std::fmt::Debug for DecodedCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map_or(0, |m| m.len());
        write!(f, "DecodedCache({n} records)")
    }
}

impl MotionDb {
    /// The decoded record `k` of motion `name` in snapshot `r`, from the cache when it was
    /// decoded before.
    pub(crate) fn decoded_one(
        &self,
        r: &mocapdb_storage::ReadTxn,
        name: &str,
        k: mocapdb_storage::RecordRef,
    ) -> Result<Decoded> {
        let lock = || self.records.0.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(d) = lock().get(&k) {
            return Ok(d.clone());
        }
        let rec = r.record_at(k)?;
        let doc = document(name, &rec.data)?;
        let d = std::sync::Arc::new((rec, doc));
        lock().insert(k, d.clone());
        Ok(d)
    }
}

/// Segment MBRs borrowed from the map: `(m, lower bounds, upper bounds)`.
pub(crate) type StoredBounds<'a> = (usize, &'a [f32], &'a [f32]);

/// One stored feature space of a record, read in place from the snapshot's map: a search
/// resolves its columns from the record alone, and reads the blobs only of motions it keeps.
pub(crate) struct SpaceView<'a> {
    name: &'a str,
    r: &'a mocapdb_storage::ReadTxn,
    rec: &'a Record,
    frames: usize,
    space: FeatureSpace,
    f: &'a StoredFeatures,
}

impl<'a> SpaceView<'a> {
    /// The stored space `space` of a decoded record, or `None` if the record lacks it.
    pub(crate) fn of(
        name: &'a str,
        r: &'a mocapdb_storage::ReadTxn,
        rec: &'a Record,
        doc: &'a StoredMotion,
        space: FeatureSpace,
    ) -> Option<SpaceView<'a>> {
        let f = doc.features.iter().find(|f| f.space == space.name())?;
        Some(SpaceView {
            name,
            r,
            rec,
            frames: space.frames_of(doc.frames, doc.frame_time),
            space,
            f,
        })
    }

    /// Every value, column-major (each page's checksum verified): borrowed from the map, or
    /// decoded for a space stored in 16 bits.
    pub(crate) fn data(&self) -> Result<std::borrow::Cow<'a, [f32]>> {
        let blob = self.blob()?;
        let data = match self.f.encoding {
            values::ValueEncoding::F32 => std::borrow::Cow::Borrowed(self.r.blob_f32(blob)?),
            values::ValueEncoding::Unit16 => {
                std::borrow::Cow::Owned(values::decode_unit16(self.r.blob(blob)?).ok_or_else(
                    || bad(self.name, format!("{} values are not 16-bit", self.f.space)),
                )?)
            }
        };
        self.fills(data.len())?;
        Ok(data)
    }

    fn blob(&self) -> Result<mocapdb_storage::BlobId> {
        self.rec
            .blobs
            .get(self.f.blob)
            .copied()
            .ok_or_else(|| bad(self.name, "missing feature blob".into()))
    }

    /// An error unless `len` values fill the columns exactly.
    fn fills(&self, len: usize) -> Result<()> {
        if Some(len) != self.f.columns.len().checked_mul(self.frames) {
            return Err(bad(
                self.name,
                format!("{} features do not fill their columns", self.f.space),
            ));
        }
        Ok(())
    }

    /// The segment MBRs, borrowed: `(m, lower bounds, upper bounds)`, segment-major over
    /// every stored column; `None` for a record written before the index.
    pub(crate) fn mbrs(&self) -> Result<Option<StoredBounds<'a>>> {
        let Some(mb) = &self.f.mbrs else {
            return Ok(None);
        };
        let blob = *self
            .rec
            .blobs
            .get(mb.blob)
            .ok_or_else(|| bad(self.name, "missing MBR blob".into()))?;
        let bounds = self.r.blob_f32(blob)?;
        let count = self.frames.div_ceil(mb.segment_frames.max(1));
        let want = count
            .checked_mul(self.f.columns.len())
            .and_then(|n| n.checked_mul(2));
        if mb.segment_frames == 0 || Some(bounds.len()) != want {
            return Err(bad(
                self.name,
                format!("{} MBRs do not fit the motion", self.f.space),
            ));
        }
        let (lo, hi) = bounds.split_at(bounds.len() / 2);
        Ok(Some((mb.segment_frames, lo, hi)))
    }

    /// The whole space, copied into a feature matrix.
    pub(crate) fn matrix(&self) -> Result<FeatureMatrix> {
        let columns = self
            .f
            .columns
            .iter()
            .map(|c| FeatureColumn {
                name: c.name.clone(),
                joint: c.joint,
                rotation: c.rotation,
                velocity: c.velocity,
            })
            .collect();
        FeatureMatrix::from_parts(self.space, columns, self.frames, self.data()?.into_owned())
            .ok_or_else(|| {
                bad(
                    self.name,
                    format!("{} features do not fill their columns", self.f.space),
                )
            })
    }

    /// Every column's MBRs, copied and checked (`lo <= hi` everywhere); `None` for a record
    /// written before the index.
    pub(crate) fn segments(&self) -> Result<Option<Segments>> {
        let Some((m, lo, hi)) = self.mbrs()? else {
            return Ok(None);
        };
        Segments::from_parts(
            m,
            self.f.columns.len(),
            self.frames,
            lo.to_vec(),
            hi.to_vec(),
        )
        .map(Some)
        .ok_or_else(|| {
            bad(
                self.name,
                format!("{} MBRs do not fit the motion", self.f.space),
            )
        })
    }
}

/// Deletes the motions `names`, their tags and sources in `w` (a motion that is not there is
/// [`Error::UnknownName`]).
fn delete_all(w: &mut mocapdb_storage::WriteTxn, names: &[String]) -> Result<()> {
    for n in names {
        motion_index::delete(w, n).map_err(|e| match e {
            Error::Storage(e) => not_found(e, n),
            e => e,
        })?;
    }
    tags::forget(w, names)?;
    sources::forget(w, names)
}

/// Refuses the catalog names mocapdb keeps for itself.
pub(crate) fn reserved(name: &str) -> Result<()> {
    if name.starts_with('\0') {
        return Err(Error::UnknownName {
            kind: "motion",
            name: name.escape_default().to_string(),
            suggestion: None,
        });
    }
    Ok(())
}

/// One stored feature space of a decoded record and its MBRs (if the record has them), copied
/// out of the map: the checker compares them with features derived afresh.
pub(crate) fn stored_space(
    name: &str,
    r: &mocapdb_storage::ReadTxn,
    rec: &Record,
    doc: &StoredMotion,
    space: FeatureSpace,
) -> Result<Option<(FeatureMatrix, Option<Segments>)>> {
    let Some(view) = SpaceView::of(name, r, rec, doc, space) else {
        return Ok(None);
    };
    Ok(Some((view.matrix()?, view.segments()?)))
}

pub(crate) fn bad(name: &str, message: String) -> Error {
    Error::BadRecord {
        motion: name.to_string(),
        message,
    }
}

fn not_found(e: mocapdb_storage::Error, name: &str) -> Error {
    match e {
        mocapdb_storage::Error::NotFound(_) => Error::UnknownName {
            kind: "motion",
            name: name.to_string(),
            suggestion: None,
        },
        e => Error::Storage(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic;

    #[test]
    fn a_space_view_reads_in_place() {
        let db = MotionDb::in_memory().unwrap();
        let take = synthetic::generate(&synthetic::Config {
            seconds: 2.0,
            fps: 30.0,
            ..Default::default()
        });
        db.insert(&take.motion).unwrap();
        let r = db.storage().begin_read();
        let (rec, doc) = record_in(&r, "synthetic").unwrap().unwrap();
        let view = SpaceView::of("synthetic", &r, &rec, &doc, FeatureSpace::Rotations).unwrap();
        let features = MotionFeatures::compute(&take.motion).rotations;
        assert_eq!(
            &*view.data().unwrap(),
            features.data(),
            "the stored values, in place"
        );
        let (m, lo, hi) = view.mbrs().unwrap().unwrap();
        let all: Vec<usize> = (0..features.columns().len()).collect();
        let ones = vec![1.0; all.len()];
        let stored =
            Segments::select_bounds(m, take.motion.frame_count(), lo, hi, &all, &ones).unwrap();
        assert_eq!(stored.frames(), take.motion.frame_count());
    }

    #[test]
    fn body_values_are_stored_in_16_bits_and_f32_records_of_version_5_still_read() {
        let db = MotionDb::in_memory().unwrap();
        let take = synthetic::generate(&synthetic::Config {
            seconds: 4.0,
            fps: 60.0,
            ..Default::default()
        });
        db.insert(&take.motion).unwrap();
        let derived = MotionFeatures::compute(&take.motion).body_space;
        assert!(!derived.columns().is_empty());
        let search = || {
            let range = crate::FrameRange { start: 20, end: 80 };
            let spec = Default::default();
            db.search(
                "synthetic",
                range,
                FeatureSpace::Body,
                &Default::default(),
                &spec,
            )
            .unwrap()
            .matches
        };
        let before = search();
        let r = db.storage().begin_read();
        let (rec, doc) = record_in(&r, "synthetic").unwrap().unwrap();
        let view = SpaceView::of("synthetic", &r, &rec, &doc, FeatureSpace::Body).unwrap();
        let f = doc.features.iter().find(|f| f.space == "body").unwrap();
        assert_eq!(f.encoding, values::ValueEncoding::Unit16);
        let stored = r.blob(rec.blobs[f.blob]).unwrap();
        assert_eq!(stored.len(), 2 * derived.data().len(), "two bytes a value");
        let read = view.data().unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&read),
            bits(derived.data()),
            "what was derived, bit for bit"
        );
        drop(r);

        // A record of version 5 keeps `body` in `f32`: rewrite this one so and read it again.
        let mut w = db.storage().begin_write().unwrap();
        let mut rec = w.get_record("synthetic").unwrap().unwrap();
        let mut doc = crate::database::record::decode(&rec.data).unwrap();
        doc.version = 5;
        let k = doc.features.iter().position(|f| f.space == "body").unwrap();
        doc.features[k].encoding = values::ValueEncoding::F32;
        let at = doc.features[k].blob;
        rec.blobs[at] = w.write_f32_blob(derived.data()).unwrap();
        rec.data = crate::database::record::encode(&doc).unwrap();
        let summary = summary_of("synthetic", &rec, &doc).unwrap();
        assert_eq!(
            summary.space(FeatureSpace::Body).unwrap().encoding,
            values::ValueEncoding::F32
        );
        w.put_record_with("synthetic", &rec, &summary.encode())
            .unwrap();
        w.commit().unwrap();
        assert_eq!(before, search(), "the same answer from f32 values");
        let r = db.storage().begin_read();
        let (rec, doc) = record_in(&r, "synthetic").unwrap().unwrap();
        let view = SpaceView::of("synthetic", &r, &rec, &doc, FeatureSpace::Body).unwrap();
        assert_eq!(bits(&view.data().unwrap()), bits(derived.data()));
        // The rewrite moved the record, which its R-tree keys name: rebuild them, as
        // compaction does, and the version 5 record is clean.
        motion_index::rebuild(&db, db.storage().begin_write().unwrap()).unwrap();
        let report = crate::maintenance::integrity::check_db(&db);
        assert!(report.is_clean(), "{report:?}");
        assert_eq!(before, search());
    }

    #[test]
    fn json_records_of_version_2_read_back_the_same() {
        let db = MotionDb::in_memory().unwrap();
        let take = synthetic::generate(&synthetic::Config {
            seconds: 3.0,
            fps: 30.0,
            ..Default::default()
        });
        db.insert(&take.motion).unwrap();
        let range = crate::FrameRange { start: 10, end: 40 };
        let search = || {
            db.search(
                "synthetic",
                range,
                FeatureSpace::Rotations,
                &Default::default(),
                &Default::default(),
            )
            .unwrap()
            .matches
        };
        let before = search();
        let mut w = db.storage().begin_write().unwrap();
        let mut rec = w.get_record("synthetic").unwrap().unwrap();
        assert_eq!(
            rec.data[..4],
            crate::database::record::MAGIC,
            "written binary"
        );
        let mut doc = crate::database::record::decode(&rec.data).unwrap();
        doc.version = 2;
        rec.data = serde_json::to_vec(&doc).unwrap();
        w.put_record("synthetic", &rec).unwrap();
        w.commit().unwrap();
        assert_eq!(db.load("synthetic").unwrap().unwrap(), take.motion);
        assert_eq!(before, search());
        let v = record_json("synthetic", &rec.data).unwrap();
        assert_eq!(v["version"], 2);
    }
}
