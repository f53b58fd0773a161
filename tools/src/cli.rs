//! Command-line definitions.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// mocapdb: find every similar occurrence of a motion-capture clip, and edit them all at once.
#[derive(Debug, Parser)]
#[command(
    name = "mocapdb",
    version,
    args_conflicts_with_subcommands = true,
    subcommand_required = false,
    arg_required_else_help = true
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// `mocapdb DB` alone opens the shell on DB.
    pub db: Option<PathBuf>,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Show what a motion file holds: skeleton, channels, frames, fps, body root, groups.
    Inspect {
        /// BVH, AMC or ASF files (an AMC finds its ASF in the same folder unless --asf is given).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Print the joint tree with offsets and channels.
        #[arg(long)]
        tree: bool,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Convert a motion file (BVH, AMC, FBX, glTF/GLB) to BVH (one motion) or GLB (every take of
    /// the input, one animation each; opens in Blender as an armature)
    Convert {
        /// Input file (.bvh, .amc, .fbx, .gltf or .glb).
        input: PathBuf,
        /// Output file: .bvh or .glb.
        output: PathBuf,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Generate a synthetic, labelled motion-capture take as BVH.
    Generate {
        /// Output BVH file.
        output: PathBuf,
        /// Length of the take in seconds.
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        /// Random seed (the same seed always gives the same take).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Frames per second.
        #[arg(long, default_value_t = 120.0)]
        fps: f64,
        /// Comma-separated actions to draw from (walk,run,jump,kick,punch,wave,idle; default all).
        #[arg(long, value_delimiter = ',')]
        actions: Vec<String>,
        /// Also write the ground-truth labels as JSON.
        #[arg(long)]
        labels: Option<PathBuf>,
    },
    /// Run the demo on generated data: a labelled take, round-tripped through BVH, searched for
    /// every kick and every walk, with each match shown beside its ground truth.
    Demo {
        /// Length of the generated take in seconds.
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Keep the generated files in this folder (default: a temporary folder, removed after).
        #[arg(long)]
        keep: Option<PathBuf>,
    },
    /// Import BVH, AMC, FBX or glTF/GLB files into a database (created if missing), named after
    /// their file stems (`stem/take` for each take of an FBX or glTF file holding several):
    /// names checked first, then files parsed, derived and written in parallel
    /// batches. All or nothing: a file that fails to read, an error, Ctrl-C or a crash leaves
    /// none of them in the database
    Import {
        /// The database file.
        db: PathBuf,
        /// Motion files, or directories searched recursively for .bvh, .amc, .fbx, .gltf and
        /// .glb files; each file becomes a motion named after its file stem (each take of a
        /// scene file `stem/take`).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Name the motion this (one file only; a scene file's takes become `NAME/take`).
        #[arg(long = "as")]
        name: Option<String>,
        /// Skip files that fail to read: report each, import the others, and exit with 1.
        #[arg(long)]
        keep_going: bool,
        /// Skip files whose motion name is already in the database.
        #[arg(long, conflicts_with = "replace")]
        skip_existing: bool,
        /// Replace motions whose name is already in the database (in the import's one last
        /// transaction, all or nothing like the rest).
        #[arg(long)]
        replace: bool,
        /// Also store and index the `positions` space with each motion (a database setting,
        /// kept for later imports). By default only `rotations`, the default space, is stored,
        /// and `ON positions` derives positions at query time.
        #[arg(long)]
        store_positions: bool,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// An interactive shell on a database (created if missing): statements end with ';'
    Shell {
        /// The database file.
        db: PathBuf,
        /// Run these statements and exit (exit code 1 on an error).
        #[arg(short = 'c', long = "command")]
        command: Option<String>,
    },
    /// Verify a database file: pages, checksums, R-tree, catalog, free list, then every
    /// motion's curves and features and its MBR index against them, on one snapshot (other
    /// processes may write meanwhile). Exit 0 clean, 1 damaged, 2 not readable as a database,
    /// 3 busy (a compaction holds it)
    Check {
        /// The database file.
        db: PathBuf,
        /// Only the storage layer (pages reachable from the newest meta slot), not the motions.
        #[arg(long)]
        quick: bool,
    },
    /// Draw a contact sheet (PNG or SVG) or play it (GIF or APNG): a clip, or with --match the
    /// clip beside its matches (stick figures at aligned frames, and curves overlaid; an
    /// animation plays them in step at the clip's frame rate)
    Render {
        /// The database file.
        db: PathBuf,
        /// The clip, e.g. 'walk_02[120:240]' (a motion name alone is the whole motion).
        clip: String,
        /// MATCH clauses: search for the clip's matches and draw them too, e.g. "LIMIT 4".
        #[arg(long = "match")]
        matches: Option<String>,
        /// Output file: a contact sheet (.png or .svg) or the clips playing in step (.gif or .apng).
        #[arg(short, long, default_value = "render.png")]
        output: PathBuf,
        /// Figures per row.
        #[arg(long, default_value_t = 5)]
        frames: u32,
        /// Plot the curves of these groups or globs (comma-separated), e.g. legs.
        #[arg(long)]
        channels: Option<String>,
    },
    /// Rewrite a database with only its live data (offline): motions contiguous, R-tree
    /// rebuilt, free pages dropped; verified by the full checker and sample queries before it
    /// replaces DB (or is written to OUT). Refuses while any other process has DB open
    Compact {
        /// The database file.
        db: PathBuf,
        /// Write the compacted database here instead of replacing DB (must not exist).
        out: Option<PathBuf>,
        /// Drop the edit history too (UNDO then has nothing to undo).
        #[arg(long)]
        drop_history: bool,
    },
    /// Run query-language statements against a database, e.g.
    /// "MATCH walk[120:240] WITH dtw(window = 10%) LIMIT 5" (grammar: docs/query-language.md)
    Query {
        /// The database file.
        db: PathBuf,
        /// One or more statements separated by ';'.
        statements: String,
        /// Output format: aligned table, or stable JSON / CSV for programs.
        #[arg(long, value_enum, default_value = "table")]
        format: crate::commands::Format,
        /// Print what the run cost to stderr when it ends: wall time and peak memory
        /// (resident set, from /proc on Linux).
        #[arg(long)]
        stats: bool,
    },
}

/// Options for reading motion files.
#[derive(Debug, Args, Clone)]
pub struct ReadArgs {
    /// ASF skeleton for AMC input (default: found beside the AMC file).
    #[arg(long)]
    pub asf: Option<PathBuf>,
    /// Frame rate to use instead of the file's (AMC files store none: 120 is assumed).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Read the frames present even if the header's `Frames:` count disagrees.
    #[arg(long)]
    pub lenient_frames: bool,
}
