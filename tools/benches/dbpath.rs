//! The product-path benchmark (issue 18): `cargo bench -p mocapdb-tools --bench dbpath`.
//!
//! Every figure is measured through the product on file databases of the realistic workload
//! (`mocapdb_tests::workload`: varied copies of the 56 CMU Daz takes, written as BVH and
//! imported with `mocapdb import`), beside the cost of touching the whole file once:
//!
//! - **T_pass**: map the file and read one byte of every 4 KiB page (median of 5);
//! - **import**: one `mocapdb import` of a directory holding the BVH files, end to end
//!   (parsing included), frames/s, median of `MOCAPDB_BENCH_IMPORT_RUNS` runs (default 3; 1
//!   at 10 M frames), each started after a `sync` so it does not share the disk with the
//!   writeback of the workload's BVH files;
//! - **cold**: one `mocapdb query DB "MATCH ..." --stats` process per query: wall time and
//!   peak resident set;
//! - **warm**: the same queries, each new, in one open `mocapdb shell DB` (`.timer on`);
//! - the query variants STRETCH 20%, EXCLUDE arms, legs only, LCSS and `ON body` (the
//!   cross-skeleton space, docs/design.md 9.11), warm and cold;
//! - **R-tree against the linear pass**, in this process on the same file: the work (f32
//!   comparisons) and time spent bounding superblocks, and the whole query's time;
//! - **the planner's estimates** (groups expected to open, windows expected to compete)
//!   against the actual counts;
//! - **dtaidistance 2.5.1** `subsequence_search` (C `dtw_ndim`, early abandoning against the
//!   k-th best) on the same legs-only channels and windows at 1 M frames, against cold
//!   legs-only queries (needs `python3` with `dtaidistance` and `numpy`; skipped otherwise).
//!
//! Queries: clips of 60, 120 or 240 frames at random positions of motions of at least 600
//! frames, `WITH dtw(window = 10%) LIMIT 10`, default space and weights. Medians over the
//! queries, p95 where asked.
//!
//! Knobs: `MOCAPDB_BENCH_DIR` (workload and databases; default `target/dbpath`),
//! `MOCAPDB_BENCH_SIZES` (frames, default `1000000,3000000`), `MOCAPDB_BENCH_10M=1` (adds
//! 10 M; its query variants only with `MOCAPDB_BENCH_10M_VARIANTS=1`),
//! `MOCAPDB_BENCH_QUERIES` (default 20), `MOCAPDB_BENCH_VARIANT_QUERIES` (default 10),
//! `MOCAPDB_BENCH_DTAI` (dtaidistance queries, default 2; 0 skips),
//! `MOCAPDB_BENCH_REIMPORT=1` (rebuild the databases), `MOCAPDB_BENCH_IMPORT_RUNS`,
//! `MOCAPDB_BENCH_IMPORT_SPLIT=1` (import in processes of 2,000 paths each, as before),
//! `MOCAPDB_BENCH_ONLY` (comma-separated sections:
//! `import,pass,cold,warm,variants,tree,planner,dtai`), `MOCAPDB_BENCH_VARIANTS` (only the
//! variants whose name starts with one of these comma-separated prefixes, e.g. `STRETCH`),
//! `MOCAPDB_BENCH_VERBOSE=1` (each cold and warm query's statement and time, to find a
//! tail's queries).

use mocapdb::database::MotionDb;
use mocapdb::search::{Plan, Request};
use mocapdb::storage::Backend;
use mocapdb_tests::workload;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

type Error = Box<dyn std::error::Error>;

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn wanted(section: &str) -> bool {
    std::env::var("MOCAPDB_BENCH_ONLY")
        .map(|v| v.split(',').any(|s| s.trim() == section))
        .unwrap_or(true)
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn p95(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * 0.95).ceil() as usize).clamp(1, v.len()) - 1]
}

const BIN: &str = env!("CARGO_BIN_EXE_mocapdb");

/// The workload's files: written once, for the largest size, with a manifest of each file's
/// frames; a smaller size imports a prefix (a larger workload starts with the smaller one's).
fn workload_files(dir: &Path, frames: usize) -> Result<Vec<(PathBuf, usize)>, Error> {
    let bvh = dir.join("bvh");
    let manifest = bvh.join("manifest.txt");
    let mut files: Vec<(PathBuf, usize)> = Vec::new();
    if let Ok(text) = std::fs::read_to_string(&manifest) {
        for line in text.lines() {
            if let Some((f, n)) = line.split_once('\t') {
                files.push((bvh.join(f), n.parse()?));
            }
        }
    }
    if files.iter().map(|f| f.1).sum::<usize>() < frames {
        let shared = mocapdb_tests::shared_dir("mocap/bvh/cmu-daz-przestr")
            .ok_or("the shared takes are missing: the workload is made from them")?;
        std::fs::create_dir_all(&bvh)?;
        eprintln!(
            "writing the workload's BVH files ({frames} frames) into {}",
            bvh.display()
        );
        let clock = Instant::now();
        let sources = workload::source_takes(&shared)?;
        let w = workload::write_workload(&sources, &bvh, frames, 18)?;
        let mut text = String::new();
        files.clear();
        for p in w.files {
            let n = declared_frames(&p)?;
            let name = p
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            text.push_str(&format!("{name}\t{n}\n"));
            files.push((p, n));
        }
        std::fs::write(&manifest, text)?;
        eprintln!(
            "  {} files in {:.1} s",
            files.len(),
            clock.elapsed().as_secs_f64()
        );
    }
    let mut out = Vec::new();
    let mut total = 0;
    for f in files {
        if total >= frames {
            break;
        }
        total += f.1;
        out.push(f);
    }
    Ok(out)
}

/// The `Frames:` count a BVH file's header declares (the workload writes exact ones).
fn declared_frames(p: &Path) -> Result<usize, Error> {
    use std::io::Read;
    let mut head = vec![0u8; 1 << 16];
    let n = std::fs::File::open(p)?.read(&mut head)?;
    let text = String::from_utf8_lossy(&head[..n]);
    let line = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("Frames:"))
        .ok_or_else(|| format!("{}: no Frames: line in its first 64 KiB", p.display()))?;
    Ok(line.trim().parse()?)
}

/// Imports `files` into a new database at `db` with one `mocapdb import` of a directory
/// holding them (hard links, made before the clock starts: a directory is how a library is
/// imported, and a command line of 22 k paths would not fit); returns the wall time. With
/// `MOCAPDB_BENCH_IMPORT_SPLIT=1`, in runs of at most 2,000 paths on the command line
/// instead, as this benchmark did before: the second process's start, last write and
/// publish are then spread over its few files.
fn import(db: &Path, files: &[(PathBuf, usize)]) -> Result<f64, Error> {
    let _ = std::fs::remove_file(db);
    let split = std::env::var("MOCAPDB_BENCH_IMPORT_SPLIT").is_ok_and(|v| v == "1");
    let linked = db.with_extension("files");
    let inputs: Vec<Vec<PathBuf>> = if split {
        files
            .chunks(2000)
            .map(|c| c.iter().map(|f| f.0.clone()).collect())
            .collect()
    } else {
        let _ = std::fs::remove_dir_all(&linked);
        std::fs::create_dir_all(&linked)?;
        for (f, _) in files {
            let name = f.file_name().ok_or("a workload file without a name")?;
            std::fs::hard_link(f, linked.join(name))?;
        }
        vec![vec![linked.clone()]]
    };
    settle_writeback();
    let clock = Instant::now();
    for args in &inputs {
        let out = Command::new(BIN)
            .arg("import")
            .arg(db)
            .args(args)
            .stderr(Stdio::inherit())
            .output()?;
        if !out.status.success() {
            return Err(format!(
                "mocapdb import failed: {}",
                String::from_utf8_lossy(&out.stdout)
            )
            .into());
        }
    }
    let secs = clock.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&linked);
    Ok(secs)
}

/// Waits for the disk to take every dirty page (`sync`), so an import is not timed while the
/// workload's own BVH files, written just before it, are still being written back (an
/// earlier run's database synced its own commits, and deleting it discards its pages): on a
/// fresh machine the first 1 M-frame imports ran beside 3.5 GB of that writeback (84-135 k
/// frames/s, against 149 k at 3 M frames afterwards). Where `sync` is missing, the import is
/// timed as things are.
fn settle_writeback() {
    let _ = Command::new("sync").status();
}

/// Maps the file and reads one byte of each 4 KiB page; returns the seconds taken.
fn touch_pass(db: &Path) -> Result<(f64, u64), Error> {
    let b = mocapdb::storage::FileBackend::open_read_only(db)?;
    let len = b.len()?;
    let clock = Instant::now();
    let map = b.map(len)?;
    let bytes = map.bytes();
    let mut sum = 0u64;
    for p in (0..bytes.len()).step_by(4096) {
        sum = sum.wrapping_add(u64::from(bytes[p]));
    }
    let t = clock.elapsed().as_secs_f64();
    std::hint::black_box(sum);
    Ok((t, len))
}

/// One query kind: a name and the clauses after the clip.
struct Variant {
    name: &'static str,
    clauses: &'static str,
}

const DTW: Variant = Variant {
    name: "DTW 10%",
    clauses: "WITH dtw(window = 10%) LIMIT 10",
};

const VARIANTS: [Variant; 5] = [
    Variant {
        name: "STRETCH 20%",
        clauses: "WITH dtw(window = 10%) STRETCH 20% LIMIT 10",
    },
    Variant {
        name: "EXCLUDE arms WITHIN 0.1",
        clauses: "WITH dtw(window = 10%) EXCLUDE arms WITHIN 0.1 LIMIT 10",
    },
    Variant {
        name: "legs only",
        clauses: "WITH dtw(window = 10%) WEIGHTS ONLY (legs = 1) LIMIT 10",
    },
    Variant {
        name: "LCSS 10%, eps 0.25",
        clauses: "WITH lcss(window = 10%, epsilon = 0.25) LIMIT 10",
    },
    Variant {
        name: "ON body",
        clauses: "ON body WITH dtw(window = 10%) LIMIT 10",
    },
];

fn variant_wanted(v: &Variant) -> bool {
    std::env::var("MOCAPDB_BENCH_VARIANTS")
        .map(|w| w.split(',').any(|p| v.name.starts_with(p.trim())))
        .unwrap_or(true)
}

/// With `MOCAPDB_BENCH_VERBOSE=1`, each statement with its time.
fn verbose(statements: &[String], ms: &[f64]) {
    if std::env::var("MOCAPDB_BENCH_VERBOSE").is_ok_and(|v| v == "1") {
        for (s, t) in statements.iter().zip(ms) {
            println!("  {t:9.1} ms  {s}");
        }
    }
}

fn statement(q: &(String, mocapdb::FrameRange), v: &Variant) -> String {
    format!("MATCH \"{}\"[{}:{}] {}", q.0, q.1.start, q.1.end, v.clauses)
}

/// One cold process per statement: (wall ms, peak MiB) each.
fn cold(db: &Path, statements: &[String]) -> Result<Vec<(f64, f64)>, Error> {
    let mut out = Vec::new();
    for s in statements {
        let clock = Instant::now();
        let o = Command::new(BIN)
            .arg("query")
            .arg(db)
            .arg(s)
            .arg("--stats")
            .output()?;
        let wall = clock.elapsed().as_secs_f64() * 1e3;
        if !o.status.success() {
            return Err(format!("{s}: {}", String::from_utf8_lossy(&o.stderr)).into());
        }
        let err = String::from_utf8_lossy(&o.stderr);
        let peak = err
            .lines()
            .find_map(|l| l.strip_prefix("stats: "))
            .and_then(|l| l.split("peak memory ").nth(1))
            .and_then(|v| v.trim_end_matches(" MiB").parse::<f64>().ok())
            .unwrap_or(f64::NAN);
        out.push((wall, peak));
    }
    Ok(out)
}

/// The statements run one after the other in one open shell, after `warmup` (not timed: the
/// shell's first query opens the database): wall ms of each, from writing it to reading the
/// shell's timer line.
fn warm(db: &Path, warmup: &str, statements: &[String]) -> Result<Vec<f64>, Error> {
    let mut child = Command::new(BIN)
        .arg("shell")
        .arg(db)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()?;
    let mut stdin = child.stdin.take().ok_or("no stdin")?;
    let mut lines = BufReader::new(child.stdout.take().ok_or("no stdout")?).lines();
    writeln!(stdin, ".timer on")?;
    let mut out = Vec::new();
    for (k, s) in std::iter::once(warmup)
        .chain(statements.iter().map(String::as_str))
        .enumerate()
    {
        let clock = Instant::now();
        writeln!(stdin, "{s};")?;
        stdin.flush()?;
        loop {
            let line = lines.next().ok_or("the shell ended early")??;
            if line.starts_with('(') && line.ends_with(" ms)") {
                break;
            }
        }
        if k > 0 {
            out.push(clock.elapsed().as_secs_f64() * 1e3);
        }
    }
    drop(stdin);
    child.wait()?;
    Ok(out)
}

struct Size {
    label: String,
    frames: usize,
    db: PathBuf,
    files: Vec<(PathBuf, usize)>,
}

fn main() -> Result<(), Error> {
    let dir = std::env::var_os("MOCAPDB_BENCH_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/dbpath"));
    std::fs::create_dir_all(&dir)?;
    let mut sizes: Vec<usize> = std::env::var("MOCAPDB_BENCH_SIZES")
        .unwrap_or_else(|_| "1000000,3000000".into())
        .split(',')
        .filter_map(|v| v.trim().parse().ok())
        .collect();
    if std::env::var("MOCAPDB_BENCH_10M").is_ok_and(|v| v == "1") && !sizes.contains(&10_000_000) {
        sizes.push(10_000_000);
    }
    let largest = sizes.iter().copied().max().unwrap_or(0);
    let all = workload_files(&dir, largest)?;
    let nq = env_usize("MOCAPDB_BENCH_QUERIES", 20);
    let nv = env_usize("MOCAPDB_BENCH_VARIANT_QUERIES", 10);
    println!(
        "# dbpath: the product path (issue 18), {} queries per size, {} per variant",
        nq, nv
    );
    let mut rows: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for &frames in &sizes {
        let mut files = Vec::new();
        let mut total = 0;
        for f in &all {
            if total >= frames {
                break;
            }
            total += f.1;
            files.push(f.clone());
        }
        let size = Size {
            label: format!("{}M", frames as f64 / 1e6),
            frames: total,
            db: dir.join(format!("w{frames}.mocapdb")),
            files,
        };
        run_size(&size, nq, nv, &mut rows)?;
    }
    println!("\n## summary");
    for (k, v) in &rows {
        println!("{k}: {}", v.join(" | "));
    }
    Ok(())
}

fn run_size(
    size: &Size,
    nq: usize,
    nv: usize,
    rows: &mut BTreeMap<String, Vec<String>>,
) -> Result<(), Error> {
    let mut row = |k: &str, v: String| {
        rows.entry(k.to_string())
            .or_default()
            .push(format!("{}: {v}", size.label))
    };
    println!(
        "\n## {} ({} frames, {} files)",
        size.label,
        size.frames,
        size.files.len()
    );
    let reimport = std::env::var("MOCAPDB_BENCH_REIMPORT").is_ok_and(|v| v == "1");
    if reimport
        || !size.db.exists()
        || wanted("import") && std::env::var("MOCAPDB_BENCH_ONLY").is_ok()
    {
        // The first import after deleting a large file meets its writeback; the median of a
        // few runs says what the command sustains.
        let runs = env_usize(
            "MOCAPDB_BENCH_IMPORT_RUNS",
            if size.frames > 5_000_000 { 1 } else { 3 },
        )
        .max(1);
        let mut rates: Vec<f64> = (0..runs)
            .map(|_| import(&size.db, &size.files).map(|secs| size.frames as f64 / secs))
            .collect::<Result<_, _>>()?;
        let rate = median(&mut rates);
        println!(
            "import: median {rate:.0} frames/s end to end over {runs} run(s) (BVH parsing included; range {:.0}-{:.0})",
            rates[0],
            rates[rates.len() - 1]
        );
        row("import frames/s", format!("{rate:.0}"));
    }
    let file_bytes = std::fs::metadata(&size.db)?.len();
    let per_frame = file_bytes as f64 / size.frames as f64;
    println!(
        "file: {:.2} GB, {per_frame:.0} bytes per frame",
        file_bytes as f64 / 1e9
    );
    row("bytes per frame", format!("{per_frame:.0}"));
    let mut passes: Vec<f64> = (0..5)
        .map(|_| touch_pass(&size.db).map(|p| p.0 * 1e3))
        .collect::<Result<_, _>>()?;
    let t_pass = median(&mut passes);
    println!("T_pass: {t_pass:.1} ms (median of 5; map the file, touch every 4 KiB page)");
    row("T_pass ms", format!("{t_pass:.1}"));
    let motions: Vec<(String, usize)> = size
        .files
        .iter()
        .map(|(p, n)| {
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            (stem, *n)
        })
        .collect();
    let queries = workload::queries(&motions, nq.max(nv) + 1, 0x18_18);
    // The last clip warms each shell up (its first query opens the database).
    let warmup = statement(&queries[queries.len() - 1], &DTW);
    let dtw: Vec<String> = queries[..nq].iter().map(|q| statement(q, &DTW)).collect();
    if wanted("cold") {
        let c = cold(&size.db, &dtw)?;
        let (mut walls, mut peaks): (Vec<f64>, Vec<f64>) = c.into_iter().unzip();
        verbose(&dtw, &walls);
        let (w, p) = (median(&mut walls), median(&mut peaks));
        let peak_share = p * 1024.0 * 1024.0 / file_bytes as f64 * 100.0;
        println!(
            "cold  DTW 10%: median {w:.1} ms ({:.2} T_pass), p95 {:.1} ms; peak RSS median {p:.0} MiB ({peak_share:.1}% of the file)",
            w / t_pass,
            p95(&mut walls)
        );
        row(
            "cold DTW median ms (T_pass)",
            format!("{w:.1} ({:.2})", w / t_pass),
        );
        row("cold peak RSS % of file", format!("{peak_share:.1}"));
    }
    if wanted("warm") {
        let mut t = warm(&size.db, &warmup, &dtw)?;
        verbose(&dtw, &t);
        let w = median(&mut t);
        println!(
            "warm  DTW 10%: median {w:.1} ms ({:.2} T_pass), p95 {:.1} ms",
            w / t_pass,
            p95(&mut t)
        );
        row(
            "warm DTW median ms (T_pass)",
            format!("{w:.1} ({:.2})", w / t_pass),
        );
    }
    // At 10 M frames the variants (EXCLUDE above all) would take most of an hour: asked for
    // with MOCAPDB_BENCH_10M_VARIANTS=1.
    let variants_here = size.frames < 5_000_000
        || std::env::var("MOCAPDB_BENCH_10M_VARIANTS").is_ok_and(|v| v == "1");
    if wanted("variants") && variants_here {
        let plain: Vec<String> = queries[..nv].iter().map(|q| statement(q, &DTW)).collect();
        let mut base = warm(&size.db, &warmup, &plain)?;
        let base_median = median(&mut base);
        for v in VARIANTS.iter().filter(|v| variant_wanted(v)) {
            let s: Vec<String> = queries[..nv].iter().map(|q| statement(q, v)).collect();
            let mut t = warm(&size.db, &warmup, &s)?;
            verbose(&s, &t);
            let (med, tail) = (median(&mut t), p95(&mut t));
            let c = cold(&size.db, &s[..nv.min(5)])?;
            let mut cw: Vec<f64> = c.iter().map(|x| x.0).collect();
            println!(
                "warm  {}: median {med:.1} ms ({:.1}x plain DTW's {base_median:.1}), p95 {tail:.1} ms ({:.1}x); cold median {:.1} ms",
                v.name,
                med / base_median,
                tail / base_median,
                median(&mut cw)
            );
            row(
                &format!("warm {} median/p95 ms", v.name),
                format!("{med:.0}/{tail:.0}"),
            );
        }
    }
    if wanted("tree") || wanted("planner") {
        in_process(size, &queries[..nq], t_pass, rows)?;
    }
    if wanted("dtai") && size.frames >= 1_000_000 && size.frames < 2_000_000 {
        dtai(size, &queries, rows)?;
    }
    Ok(())
}

/// R-tree against linear pass, and the planner's estimates, in this process on the file.
/// Each way, a query runs first on a freshly opened database (cold: nothing decoded or cached
/// in the process, the page cache warm) and then again (warm). The work before the candidate
/// superblocks is the CPU time spent bounding tree nodes and superblocks (`Stats::top_micros`:
/// node entries and superblock bounds for the tree, every superblock's bound for the linear
/// pass), summed over threads.
fn in_process(
    size: &Size,
    queries: &[(String, mocapdb::FrameRange)],
    _t_pass: f64,
    rows: &mut BTreeMap<String, Vec<String>>,
) -> Result<(), Error> {
    #[derive(Default)]
    struct Way {
        cold_ms: Vec<f64>,
        warm_ms: Vec<f64>,
        cold_top: Vec<f64>,
        warm_top: Vec<f64>,
    }
    let mut ways = [Way::default(), Way::default()];
    let mut reached = Vec::new();
    let mut groups_ratio = Vec::new();
    let mut compete_ratio = Vec::new();
    for q in queries {
        let mut req = Request::new(&q.0, q.1);
        req.plan = Plan::Index;
        let mut supers = [0u64; 2];
        for (k, tree) in [true, false].into_iter().enumerate() {
            req.tree = tree;
            let db = MotionDb::open(&size.db)?;
            let clock = Instant::now();
            let cold = db.run(&req)?;
            ways[k].cold_ms.push(clock.elapsed().as_secs_f64() * 1e3);
            let clock = Instant::now();
            let warm = db.run(&req)?;
            ways[k].warm_ms.push(clock.elapsed().as_secs_f64() * 1e3);
            ways[k].cold_top.push(cold.stats.top_micros as f64 / 1e3);
            ways[k].warm_top.push(warm.stats.top_micros as f64 / 1e3);
            supers[k] = if tree {
                warm.stats.leaves
            } else {
                warm.stats.supers
            };
            if tree {
                let mut r = Request::new(&q.0, q.1);
                r.plan = Plan::Auto;
                if let Some(e) = db.choose_plan(&r)?.1 {
                    let s = &warm.stats;
                    groups_ratio.push(e.expanded * e.groups as f64 / s.expanded.max(1) as f64);
                    compete_ratio.push(e.competitive * e.windows as f64 / s.exact.max(1) as f64);
                }
            }
        }
        reached.push(supers[0] as f64 / supers[1].max(1) as f64 * 100.0);
    }
    let [tree, linear] = &mut ways;
    for (what, t, l) in [
        ("cold", &mut tree.cold_ms, &mut linear.cold_ms),
        ("warm", &mut tree.warm_ms, &mut linear.warm_ms),
    ] {
        let (t, l) = (median(t), median(l));
        println!(
            "r-tree vs linear pass, {what} query: median {t:.1} ms against {l:.1} ms ({:.2}x)",
            l / t
        );
    }
    let mut ratios = Vec::new();
    for (what, t, l) in [
        ("cold", &mut tree.cold_top, &mut linear.cold_top),
        ("warm", &mut tree.warm_top, &mut linear.warm_top),
    ] {
        let (t, l) = (median(t), median(l));
        ratios.push(format!("{what} {:.1}x", l / t.max(1e-3)));
        println!(
            "r-tree vs linear pass, {what}: CPU before the candidate superblocks median {t:.2} ms against {l:.2} ms ({:.1}x less)",
            l / t.max(1e-3)
        );
    }
    println!(
        "r-tree: superblocks reached {:.1}% of all (median)",
        median(&mut reached)
    );
    rows.entry("r-tree work before candidates (linear / tree)".into())
        .or_default()
        .push(format!("{}: {}", size.label, ratios.join(", ")));
    let (g, c) = (median(&mut groups_ratio), median(&mut compete_ratio));
    println!(
        "planner: groups expected to open / actual median {g:.2}, windows expected to compete / exact distances median {c:.2}"
    );
    rows.entry("planner estimate / actual (groups, windows)".into())
        .or_default()
        .push(format!("{}: {g:.2}, {c:.2}", size.label));
    Ok(())
}

/// The best match's distance of statement `s`.
fn top1(db: &MotionDb, s: &str) -> Result<f64, Error> {
    for out in db.execute_text(s)? {
        if let mocapdb::execute::Output::Matches { result, .. } = out {
            return Ok(result.matches.first().map_or(f64::NAN, |m| m.distance));
        }
    }
    Err(format!("{s}: no result set").into())
}

/// dtaidistance's subsequence search on the legs-only channels of the first queries.
fn dtai(
    size: &Size,
    queries: &[(String, mocapdb::FrameRange)],
    rows: &mut BTreeMap<String, Vec<String>>,
) -> Result<(), Error> {
    let n = env_usize("MOCAPDB_BENCH_DTAI", 2).min(queries.len());
    if n == 0 {
        return Ok(());
    }
    let check = Command::new("python3")
        .args(["-c", "import dtaidistance, numpy"])
        .output();
    if !check.is_ok_and(|o| o.status.success()) {
        println!("dtaidistance: SKIPPED (python3 with dtaidistance 2.5.1 and numpy not found)");
        return Ok(());
    }
    let db = MotionDb::open(&size.db)?;
    let tmp = size.db.with_extension("dtai");
    std::fs::create_dir_all(&tmp)?;
    // Every motion's legs-only rotations, as mocapdb compares them (weight 1: scale 1).
    let legs = mocapdb::matching::prepare::WeightSpec {
        only: true,
        entries: vec![("legs".into(), 1.0)],
    };
    let names = db.names()?;
    let mut offsets = vec![0u64];
    let mut data: Vec<f64> = Vec::new();
    let mut width = 0;
    for name in &names {
        let m = db.load(name)?.ok_or("motion vanished")?;
        let f = db.load_features(name)?.ok_or("motion vanished")?;
        let w = mocapdb::matching::prepare::resolve_weights(&m, &f.rotations, &legs)?;
        let sel = mocapdb::matching::prepare::select(&f.rotations, &w)?;
        let s = mocapdb::matching::prepare::series(&f.rotations, &sel).ok_or("no legs")?;
        width = s.width;
        data.extend(s.data.iter().map(|&v| f64::from(v)));
        offsets.push(data.len() as u64 / width as u64);
    }
    let write = |p: &Path, bytes: &[u8]| std::fs::write(p, bytes);
    write(
        &tmp.join("data.f64"),
        &data
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>(),
    )?;
    write(
        &tmp.join("offsets.u64"),
        &offsets
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>(),
    )?;
    let index: BTreeMap<&str, usize> = names
        .iter()
        .enumerate()
        .map(|(i, n)| (n.as_str(), i))
        .collect();
    let mut spec = String::new();
    for q in &queries[..n] {
        let i = index[q.0.as_str()];
        spec.push_str(&format!("{} {} {}\n", i, q.1.start, q.1.end));
    }
    write(&tmp.join("queries.txt"), spec.as_bytes())?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/dtai_search.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(&tmp)
        .arg(width.to_string())
        .output()?;
    if !out.status.success() {
        return Err(format!(
            "dtaidistance script failed: {}",
            String::from_utf8_lossy(&out.stderr)
        )
        .into());
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut theirs: Vec<f64> = text
        .lines()
        .filter_map(|l| l.strip_prefix("seconds "))
        .filter_map(|v| v.trim().parse::<f64>().ok())
        .map(|s| s * 1e3)
        .collect();
    let statements: Vec<String> = queries[..n]
        .iter()
        .map(|q| statement(q, &VARIANTS[2]))
        .collect();
    let ours_top1: Vec<f64> = statements
        .iter()
        .map(|s| top1(&db, s))
        .collect::<Result<_, _>>()?;
    // The cold processes open the file themselves: the writer's lock must be free.
    drop(db);
    let mut ours: Vec<f64> = cold(&size.db, &statements)?.iter().map(|c| c.0).collect();
    let (t, o) = (median(&mut theirs), median(&mut ours));
    println!(
        "dtaidistance subsequence_search, legs only ({width} channels): median {:.1} s per query; mocapdb cold legs-only {o:.1} ms: {:.0}x faster",
        t / 1e3,
        t / o
    );
    let theirs_top1: Vec<&str> = text.lines().filter(|l| l.starts_with("top1")).collect();
    for (l, ours) in theirs_top1.iter().zip(&ours_top1) {
        println!("  dtaidistance {l}; mocapdb top1 {ours:.6}");
    }
    rows.entry("dtaidistance / mocapdb cold".into())
        .or_default()
        .push(format!("{}: {:.0}x", size.label, t / o));
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}
