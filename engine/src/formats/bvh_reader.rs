//! BVH reader: one streaming pass over the bytes.
//!
//! Tolerates what real files do: CRLF or lone-CR line ends, tabs, blank lines, a UTF-8 BOM,
//! case-insensitive keywords, joint names with spaces (joined with `_`), any channel order,
//! 0 to 6 channels on any joint, a missing or named `End Site`, several `ROOT`s, scientific
//! notation and a `Frame Time` with many digits. Refuses, with the file, line and column,
//! anything it cannot read faithfully: non-numbers, NaN or infinite values, a frame line with
//! the wrong number of values, a `Frames:` count that disagrees with the data (unless
//! [`BvhOptions::lenient_frame_count`]), unclosed braces. Memory is bounded by the input: a
//! header claiming a billion frames reserves no more than the bytes present could hold.

use super::number::{fast_prefix, parse_f32};
use super::scanner::{Scanner, Token};
use crate::error::{Error, Format, Result};
use crate::model::motion::Motion;
use crate::model::motion::{MAX_FRAME_TIME, MIN_FRAME_TIME};
use crate::model::skeleton::{ChannelKind, Joint, Skeleton};
use std::io::Read;
use std::path::Path;

/// Most joints a BVH hierarchy may declare.
pub const MAX_JOINTS: usize = 65_536;
/// Deepest joint nesting accepted.
pub const MAX_DEPTH: usize = 1_024;

/// Reader options.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BvhOptions {
    /// Accept a `Frames:` count that differs from the frame lines present (read the lines, and
    /// report the difference as a warning) instead of failing.
    pub lenient_frame_count: bool,
}

/// A parsed BVH file.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhFile {
    /// The motion (named after the file stem by [`read_bvh`]).
    pub motion: Motion,
    /// The `Frames:` count the header declared.
    pub declared_frames: usize,
    /// Things that were accepted but deserve a look.
    pub warnings: Vec<String>,
}

/// Reads a BVH file from disk; the motion is named after the file stem. The frame lines are
/// streamed into the channel curves: memory holds the header, a buffer and the curves, not
/// the file's text.
pub fn read_bvh(path: &Path, options: BvhOptions) -> Result<BvhFile> {
    let (file, len) = super::source::open_regular(path)?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "motion".into());
    let mut input = std::io::BufReader::with_capacity(
        1 << 20,
        super::source::Hashing::new(file.take(super::MAX_FILE_BYTES)),
    );
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut bvh = parse_stream(
        &mut input,
        len,
        &name,
        &path.display().to_string(),
        options,
        io,
    )?;
    // Whatever the parser left unread (nothing, for a whole file) counts in the hash too.
    std::io::copy(&mut input, &mut std::io::sink()).map_err(io)?;
    bvh.motion.set_source(Some(input.into_inner().source(path)));
    Ok(bvh)
}

/// Parses BVH bytes. `name` names the motion, `file` is used in error messages.
///
/// ```
/// let text = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n \
///             End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n1 2 3\n4 5 6\n";
/// let bvh = mocapdb::formats::parse_bvh(text.as_bytes(), "tiny", "tiny.bvh", Default::default()).unwrap();
/// assert_eq!(bvh.motion.frame_count(), 2);
/// assert_eq!(bvh.motion.curve(1), &[2.0, 5.0]);
/// ```
pub fn parse_bvh(bytes: &[u8], name: &str, file: &str, options: BvhOptions) -> Result<BvhFile> {
    parse_stream(bytes, bytes.len() as u64, name, file, options, |source| {
        Error::Io {
            path: file.into(),
            source,
        }
    })
}

/// The most bytes of header (hierarchy and the `MOTION` lines) read before the frames.
const MAX_HEADER: usize = 64 << 20;

/// Parses a BVH from `input` (`len` bytes, for sizing): the header is read whole and parsed
/// as before, then the frame lines one at a time straight into channel-major curves.
fn parse_stream(
    mut input: impl std::io::BufRead,
    len: u64,
    name: &str,
    file: &str,
    options: BvhOptions,
    io: impl Fn(std::io::Error) -> Error,
) -> Result<BvhFile> {
    let (header, at_end) = read_header(&mut input).map_err(&io)?;
    let mut p = Parser {
        s: Scanner::new(&header),
        file,
    };
    let joints = p.hierarchy()?;
    let skeleton = Skeleton::new(joints).map_err(|e| p.err_here(e.to_string()))?;
    let (declared, frames_line, frame_time) = p.motion_header()?;
    let channels = skeleton.channel_count();
    if channels == 0 {
        return Err(
            p.err_here("the hierarchy declares no channels, so there is no motion to read".into())
        );
    }
    let left = len.saturating_sub(header.len() as u64) as usize + p.s.rest().len();
    let mut curves = Curves::new(channels, declared.min(left / (2 * channels) + 1));
    let first = p.s.line();
    let mut feed = FrameFeed {
        lenient: options.lenient_frame_count,
        short: None,
    };
    if at_end {
        // The whole input is in the header buffer (a file with lone-CR line ends, or a short
        // one): its rest holds the frame lines.
        let rest = p.s.rest();
        let sep = if rest.contains(&b'\n') { b'\n' } else { b'\r' };
        for (line, raw) in (first..).zip(rest.split(|&b| b == sep)) {
            feed.feed(&p, raw, line, &mut curves)?;
        }
    } else {
        let mut line = first;
        let mut rest = p.s.rest().to_vec();
        loop {
            let done = input.read_until(b'\n', &mut rest).map_err(&io)? == 0;
            if rest.last() == Some(&b'\n') || done {
                let raw = rest.strip_suffix(b"\n").unwrap_or(&rest);
                feed.feed(&p, raw, line, &mut curves)?;
                line += 1;
                rest.clear();
            }
            if done {
                break;
            }
        }
    }
    let found = curves.frames;
    let mut warnings: Vec<String> = feed.warning(channels).into_iter().collect();
    if found != declared {
        let msg = format!(
            "the header (line {frames_line}) declares {declared} frames but the file holds {found}"
        );
        if !options.lenient_frame_count {
            return Err(Error::Parse {
                format: Format::Bvh,
                file: file.to_string(),
                line: frames_line,
                column: 1,
                message: format!(
                    "{msg} (truncated file? read the frames present with --lenient-frames)"
                ),
            });
        }
        warnings.push(msg);
    }
    let motion = Motion::new(name, skeleton, frame_time, found, curves.finish())
        .map_err(|e| p.err_here(e.to_string()))?;
    Ok(BvhFile {
        motion,
        declared_frames: declared,
        warnings,
    })
}

/// The input up to and including the `Frame Time` line (or all of it, or [`MAX_HEADER`]
/// bytes), and whether the input ended there.
fn read_header(input: &mut impl std::io::BufRead) -> std::io::Result<(Vec<u8>, bool)> {
    let mut header = Vec::new();
    loop {
        let start = header.len();
        if input.read_until(b'\n', &mut header)? == 0 {
            return Ok((header, true));
        }
        let line = String::from_utf8_lossy(&header[start..]).to_ascii_lowercase();
        if line.trim_start().starts_with("frame time") || header.len() > MAX_HEADER {
            return Ok((header, false));
        }
    }
}

/// Channel curves filled frame by frame, channel-major: channel `c`'s frame `f` at
/// `c * cap + f`, so no frame-major copy is ever made. `cap` grows (doubling, the columns
/// moved apart) when a file holds more frames than it declared.
struct Curves {
    values: Vec<f32>,
    channels: usize,
    cap: usize,
    frames: usize,
    /// The line being read, kept from line to line (an allocation per frame was measurable).
    row: Vec<f32>,
}

impl Curves {
    fn new(channels: usize, cap: usize) -> Curves {
        Curves {
            values: vec![0.0; channels * cap.max(1)],
            channels,
            cap: cap.max(1),
            frames: 0,
            row: Vec::with_capacity(channels),
        }
    }

    /// Adds one frame's values (in channel order).
    fn push(&mut self, row: &[f32]) {
        if self.frames == self.cap {
            let cap = self.cap * 2;
            let mut grown = vec![0.0; self.channels * cap];
            for c in 0..self.channels {
                grown[c * cap..c * cap + self.frames]
                    .copy_from_slice(&self.values[c * self.cap..c * self.cap + self.frames]);
            }
            (self.values, self.cap) = (grown, cap);
        }
        for (c, &v) in row.iter().enumerate() {
            self.values[c * self.cap + self.frames] = v;
        }
        self.frames += 1;
    }

    /// The curves of the frames pushed, `channels * frames` values (the columns moved
    /// together in place: each moves down, so none overwrites one not yet moved).
    fn finish(mut self) -> Vec<f32> {
        let n = self.frames;
        for c in 1..self.channels {
            self.values
                .copy_within(c * self.cap..c * self.cap + n, c * n);
        }
        self.values.truncate(self.channels * n);
        self.values.shrink_to_fit();
        self.values
    }
}

struct Parser<'a> {
    s: Scanner<'a>,
    file: &'a str,
}

impl<'a> Parser<'a> {
    fn err(&self, line: usize, column: usize, message: String) -> Error {
        Error::Parse {
            format: Format::Bvh,
            file: self.file.to_string(),
            line,
            column,
            message,
        }
    }

    fn err_here(&self, message: String) -> Error {
        self.err(self.s.line(), self.s.column(), message)
    }

    fn err_at(&self, t: &Token<'_>, message: String) -> Error {
        self.err(t.line, t.column, message)
    }

    fn token(&mut self, expected: &str) -> Result<Token<'a>> {
        self.s
            .next_token()
            .ok_or_else(|| self.err_here(format!("expected {expected}, found the end of the file")))
    }

    fn keyword(&mut self, kw: &str) -> Result<Token<'a>> {
        let t = self.token(&format!("'{kw}'"))?;
        if !t.is(kw) {
            return Err(self.err_at(&t, format!("expected '{kw}', found '{}'", t.as_str())));
        }
        Ok(t)
    }

    fn number(&mut self, what: &str) -> Result<f64> {
        let t = self.token(what)?;
        let v = std::str::from_utf8(t.text)
            .ok()
            .and_then(|s| s.parse::<f64>().ok());
        match v {
            Some(v) if v.is_finite() => Ok(v),
            Some(_) => Err(self.err_at(
                &t,
                format!("{what} '{}' is not a finite number", t.as_str()),
            )),
            None => Err(self.err_at(&t, format!("expected {what}, found '{}'", t.as_str()))),
        }
    }

    /// The joint name: the rest of the line, words joined by `_`. Returns whether a `{` ended it.
    fn joint_name(&mut self, keyword: &Token<'_>) -> Result<(String, bool)> {
        let mut words = Vec::new();
        let mut brace = false;
        while let Some(t) = self.s.next_on_line() {
            let text = t.as_str().into_owned();
            if let Some(w) = text.strip_suffix('{') {
                if !w.is_empty() {
                    words.push(w.to_string());
                }
                brace = true;
                break;
            }
            words.push(text);
        }
        if words.is_empty() {
            return Err(self.err_at(
                keyword,
                format!("expected a joint name after '{}'", keyword.as_str()),
            ));
        }
        Ok((words.join("_"), brace))
    }

    fn hierarchy(&mut self) -> Result<Vec<Joint>> {
        self.keyword("HIERARCHY")?;
        let mut joints: Vec<Joint> = Vec::new();
        let mut stack: Vec<usize> = Vec::new();
        loop {
            let t = self.token("ROOT, JOINT, End Site, OFFSET, CHANNELS, '}' or MOTION")?;
            if t.is("ROOT") || t.is("JOINT") {
                if t.is("ROOT") != stack.is_empty() {
                    let msg = if stack.is_empty() {
                        "a JOINT must be inside a ROOT or JOINT block".to_string()
                    } else {
                        "ROOT inside another joint's block; use JOINT".to_string()
                    };
                    return Err(self.err_at(&t, msg));
                }
                if joints.len() >= MAX_JOINTS {
                    return Err(self.err_at(&t, format!("more than {MAX_JOINTS} joints")));
                }
                if stack.len() >= MAX_DEPTH {
                    return Err(self.err_at(&t, format!("joints nested deeper than {MAX_DEPTH}")));
                }
                let (name, brace) = self.joint_name(&t)?;
                if !brace {
                    self.keyword("{")?;
                }
                joints.push(Joint {
                    name,
                    parent: stack.last().copied(),
                    offset: [0.0; 3],
                    channels: Vec::new(),
                    end_site: None,
                });
                stack.push(joints.len() - 1);
            } else if t.is("End") {
                let Some(&j) = stack.last() else {
                    return Err(self.err_at(&t, "End Site outside any joint".into()));
                };
                self.keyword("Site")?;
                while self.s.next_on_line().is_some() {}
                self.keyword("{")?;
                let off = self.offset_line()?;
                self.keyword("}")?;
                if joints[j].end_site.replace(off).is_some() {
                    return Err(self.err_at(
                        &t,
                        format!("joint '{}' has a second End Site", joints[j].name),
                    ));
                }
            } else if t.is("OFFSET") {
                let Some(&j) = stack.last() else {
                    return Err(self.err_at(&t, "OFFSET outside any joint".into()));
                };
                joints[j].offset = self.offset_values()?;
            } else if t.is("CHANNELS") {
                let Some(&j) = stack.last() else {
                    return Err(self.err_at(&t, "CHANNELS outside any joint".into()));
                };
                joints[j].channels = self.channel_list()?;
            } else if t.is("}") {
                if stack.pop().is_none() {
                    return Err(self.err_at(&t, "'}' without a matching '{'".into()));
                }
            } else if t.is("MOTION") {
                if let Some(&j) = stack.last() {
                    return Err(self.err_at(
                        &t,
                        format!(
                            "MOTION before the block of joint '{}' was closed with '}}'",
                            joints[j].name
                        ),
                    ));
                }
                if joints.is_empty() {
                    return Err(self.err_at(&t, "the hierarchy has no ROOT".into()));
                }
                return Ok(joints);
            } else {
                return Err(self.err_at(
                    &t,
                    format!("expected ROOT, JOINT, End Site, OFFSET, CHANNELS, '}}' or MOTION, found '{}'", t.as_str()),
                ));
            }
        }
    }

    fn offset_line(&mut self) -> Result<[f64; 3]> {
        self.keyword("OFFSET")?;
        self.offset_values()
    }

    fn offset_values(&mut self) -> Result<[f64; 3]> {
        Ok([
            self.number("an OFFSET x value")?,
            self.number("an OFFSET y value")?,
            self.number("an OFFSET z value")?,
        ])
    }

    fn channel_list(&mut self) -> Result<Vec<ChannelKind>> {
        let t = self.token("a channel count")?;
        let n: usize = t.as_str().parse().map_err(|_| {
            self.err_at(
                &t,
                format!("expected a channel count (0-6), found '{}'", t.as_str()),
            )
        })?;
        if n > 6 {
            return Err(self.err_at(
                &t,
                format!("a joint can have at most 6 channels, this one declares {n}"),
            ));
        }
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let c = self.token("a channel name")?;
            let kind = ChannelKind::from_bvh_name(&c.as_str()).ok_or_else(|| {
                self.err_at(
                    &c,
                    format!(
                        "expected a channel name (Xposition ... Zrotation), found '{}'",
                        c.as_str()
                    ),
                )
            })?;
            if out.contains(&kind) {
                return Err(self.err_at(&c, format!("channel {kind} listed twice")));
            }
            out.push(kind);
        }
        Ok(out)
    }

    /// Reads `Frames: N` and `Frame Time: t`, tolerating `Frames:N` and `Frames :`.
    fn motion_header(&mut self) -> Result<(usize, usize, f64)> {
        let t = self.token("'Frames:'")?;
        let line = t.line;
        let text = t.as_str().to_ascii_lowercase();
        let count_text = match text.strip_prefix("frames") {
            Some("") => {
                let c = self.token("':'")?;
                if c.is(":") {
                    self.token("a frame count")?.as_str().into_owned()
                } else {
                    c.as_str().trim_start_matches(':').to_string()
                }
            }
            Some(":") => self.token("a frame count")?.as_str().into_owned(),
            Some(rest) if rest.starts_with(':') => rest[1..].to_string(),
            _ => return Err(self.err_at(&t, format!("expected 'Frames:', found '{}'", t.as_str()))),
        };
        let frames: usize = count_text.parse().map_err(|_| {
            self.err(
                line,
                t.column,
                format!("expected a frame count after 'Frames:', found '{count_text}'"),
            )
        })?;
        self.keyword("Frame")?;
        let tt = self.token("'Time:'")?;
        let time_text = match tt.as_str().to_ascii_lowercase().as_str() {
            "time:" => self.token("a frame time")?,
            "time" => {
                self.keyword(":")?;
                self.token("a frame time")?
            }
            _ => return Err(self.err_at(&tt, format!("expected 'Time:', found '{}'", tt.as_str()))),
        };
        let frame_time = time_text
            .as_str()
            .parse::<f64>()
            .ok()
            .filter(|v| (MIN_FRAME_TIME..=MAX_FRAME_TIME).contains(v));
        let Some(frame_time) = frame_time else {
            return Err(self.err_at(
                &time_text,
                format!(
                    "expected a frame time from {MIN_FRAME_TIME} to {MAX_FRAME_TIME} seconds, found '{}'",
                    time_text.as_str()
                ),
            ));
        };
        self.s.skip_line();
        Ok((frames, line, frame_time))
    }

    /// Reads one frame line into `curves`: a blank line adds nothing, any other must hold
    /// exactly one number per channel; one with fewer is returned, not stored.
    fn frame_line(&self, raw: &[u8], line: usize, curves: &mut Curves) -> Result<Option<Short>> {
        let channels = curves.channels;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let mut row = std::mem::take(&mut curves.row);
        row.clear();
        let mut i = 0;
        while i < raw.len() {
            while i < raw.len() && raw[i].is_ascii_whitespace() {
                i += 1;
            }
            if i == raw.len() {
                break;
            }
            let start = i;
            if row.len() == channels {
                return Err(self.err(
                    line,
                    start + 1,
                    format!(
                        "frame line holds more than the {channels} values the hierarchy declares"
                    ),
                ));
            }
            // One pass for the common number: parse it and find its end together.
            if let Some((v, used)) = fast_prefix(&raw[i..])
                && raw.get(i + used).is_none_or(u8::is_ascii_whitespace)
            {
                // The fast path only yields finite values.
                row.push(v);
                i += used;
                continue;
            }
            while i < raw.len() && !raw[i].is_ascii_whitespace() {
                i += 1;
            }
            let tok = &raw[start..i];
            match parse_f32(tok) {
                Some(v) if v.is_finite() => row.push(v),
                Some(_) => {
                    return Err(self.err(
                        line,
                        start + 1,
                        format!(
                            "value '{}' is not a finite 32-bit number (NaN, infinite or too large)",
                            String::from_utf8_lossy(tok)
                        ),
                    ));
                }
                None => {
                    return Err(self.err(
                        line,
                        start + 1,
                        format!(
                            "expected a number, found '{}'",
                            String::from_utf8_lossy(tok)
                        ),
                    ));
                }
            }
        }
        let values = row.len();
        let short = (values != 0 && values != channels).then_some(Short {
            line,
            column: i + 1,
            values,
        });
        // A blank line adds nothing, even to a hierarchy without channels.
        if values != 0 && values == channels {
            curves.push(&row);
        }
        curves.row = row;
        Ok(short)
    }

    /// The error of a frame line with too few values.
    fn short_error(&self, short: Short, channels: usize) -> Error {
        self.err(
            short.line,
            short.column,
            format!(
                "frame line holds {} values, the hierarchy declares {channels} channels",
                short.values
            ),
        )
    }
}

/// A frame line with fewer values than channels (not stored).
#[derive(Debug, Clone, Copy)]
struct Short {
    line: usize,
    column: usize,
    values: usize,
}

/// Frame lines as they come: a short line is an error, except under
/// [`BvhOptions::lenient_frame_count`] when it is the last line with values (a file cut off
/// in the middle of its last frame), which is dropped with a warning.
struct FrameFeed {
    lenient: bool,
    short: Option<Short>,
}

impl FrameFeed {
    fn feed(&mut self, p: &Parser<'_>, raw: &[u8], line: usize, curves: &mut Curves) -> Result<()> {
        let blank = raw.iter().all(u8::is_ascii_whitespace);
        if let (Some(s), false) = (self.short, blank) {
            return Err(p.short_error(s, curves.channels));
        }
        match p.frame_line(raw, line, curves)? {
            Some(s) if self.lenient => self.short = Some(s),
            Some(s) => return Err(p.short_error(s, curves.channels)),
            None => {}
        }
        Ok(())
    }

    /// The warning for a dropped last line, if there was one.
    fn warning(&self, channels: usize) -> Option<String> {
        self.short.map(|s| {
            format!(
                "line {} holds {} of the {channels} values of a frame (a truncated last frame): dropped",
                s.line, s.values
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Left Leg\n\t{\n\t\tOFFSET 1 -2 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 -3 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.0083333\n0 1 2 3 4 5 6 7 8\n1 1 2 3 4 5 6 7 8\n";

    fn parse(s: &str) -> Result<BvhFile> {
        parse_bvh(s.as_bytes(), "t", "t.bvh", BvhOptions::default())
    }

    fn err_of(s: &str) -> (usize, usize, String) {
        match parse(s) {
            Err(Error::Parse {
                line,
                column,
                message,
                ..
            }) => (line, column, message),
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn reads_a_small_file() {
        let b = parse(SMALL).unwrap();
        let m = &b.motion;
        assert_eq!(m.frame_count(), 2);
        assert_eq!(m.skeleton().joint_count(), 2);
        assert_eq!(m.skeleton().joint(1).name, "Left_Leg");
        assert_eq!(m.skeleton().joint(1).end_site, Some([0.0, -3.0, 0.0]));
        assert_eq!(m.frame_time(), 0.0083333);
        assert_eq!(m.curve(0), &[0.0, 1.0]);
        assert_eq!(m.skeleton().channel_name(8), "Left_Leg.Yrotation");
    }

    #[test]
    fn crlf_tabs_and_blank_lines() {
        let s = SMALL.replace('\n', "\r\n").replace("0 1 2", "\r\n0 1 2");
        assert_eq!(parse(&s).unwrap().motion.frame_count(), 2);
        let cr = SMALL.replace('\n', "\r");
        assert_eq!(parse(&cr).unwrap().motion.frame_count(), 2);
    }

    #[test]
    fn lowercase_keywords_and_glued_frames() {
        let s = SMALL
            .replace("HIERARCHY", "hierarchy")
            .replace("Frames: 2", "Frames:2")
            .replace("End Site", "End Site named_tip");
        assert_eq!(parse(&s).unwrap().motion.frame_count(), 2);
    }

    #[test]
    fn scientific_notation() {
        let s = SMALL.replace("0 1 2 3 4 5 6 7 8", "0 1e0 2E+0 3.0e-0 4 5 6 7 -8.5e-06");
        let m = parse(&s).unwrap().motion;
        assert_eq!(m.value(0, 1), 1.0);
        assert!((m.value(0, 8) + 8.5e-6).abs() < 1e-9);
    }

    #[test]
    fn missing_end_site_and_zero_channels() {
        let s = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\nJOINT b\n{\nOFFSET 0 1 0\nCHANNELS 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 1\n5\n";
        let m = parse(s).unwrap().motion;
        assert_eq!(m.skeleton().joint(1).end_site, None);
        assert_eq!(m.skeleton().channel_count(), 1);
    }

    #[test]
    fn wrong_value_count_names_the_line() {
        let s = SMALL.replace("1 1 2 3 4 5 6 7 8", "1 1 2 3 4 5 6 7");
        let (line, _, msg) = err_of(&s);
        assert_eq!(line, 20);
        assert!(msg.contains("holds 8 values"), "{msg}");
        let s = SMALL.replace("1 1 2 3 4 5 6 7 8", "1 1 2 3 4 5 6 7 8 9");
        let (line, col, msg) = err_of(&s);
        assert_eq!((line, col), (20, 19));
        assert!(msg.contains("more than the 9"), "{msg}");
    }

    #[test]
    fn bad_numbers_name_the_column() {
        let (line, col, msg) = err_of(&SMALL.replace("0 1 2 3", "0 1 x 3"));
        assert_eq!((line, col), (19, 5));
        assert!(msg.contains("expected a number, found 'x'"), "{msg}");
        let (_, _, msg) = err_of(&SMALL.replace("0 1 2 3", "0 1 nan 3"));
        assert!(msg.contains("not a finite"), "{msg}");
        let (_, _, msg) = err_of(&SMALL.replace("0 1 2 3", "0 1 1e300 3"));
        assert!(msg.contains("not a finite"), "{msg}");
        let (_, _, msg) = err_of(&SMALL.replace("OFFSET 1 -2 0", "OFFSET 1 inf 0"));
        assert!(msg.contains("not a finite"), "{msg}");
    }

    #[test]
    fn frame_count_mismatch() {
        let s = SMALL.replace("Frames: 2", "Frames: 3");
        let (line, _, msg) = err_of(&s);
        assert_eq!(line, 17);
        assert!(
            msg.contains("declares 3 frames but the file holds 2"),
            "{msg}"
        );
        let b = parse_bvh(
            s.as_bytes(),
            "t",
            "t",
            BvhOptions {
                lenient_frame_count: true,
            },
        )
        .unwrap();
        assert_eq!(b.motion.frame_count(), 2);
        assert_eq!(b.warnings.len(), 1);
    }

    #[test]
    fn lenient_frames_drop_a_truncated_last_line_only() {
        let lenient = BvhOptions {
            lenient_frame_count: true,
        };
        let cut = SMALL.replace("1 1 2 3 4 5 6 7 8\n", "1 1 2 3\n");
        let (line, _, msg) = err_of(&cut);
        assert_eq!(line, 20, "{msg}");
        assert!(msg.contains("holds 4 values"), "{msg}");
        let b = parse_bvh(cut.as_bytes(), "t", "t", lenient).unwrap();
        assert_eq!(b.motion.frame_count(), 1);
        assert!(
            b.warnings[0].contains("line 20 holds 4 of the 9 values"),
            "{:?}",
            b.warnings
        );
        // A short line with frames after it is damage, not truncation.
        let middle = SMALL.replace("0 1 2 3 4 5 6 7 8\n", "0 1 2\n");
        assert!(parse_bvh(middle.as_bytes(), "t", "t", lenient).is_err());
    }

    #[test]
    fn absurd_frame_count_does_not_allocate() {
        let s = SMALL.replace("Frames: 2", "Frames: 18446744073709551615");
        let (_, _, msg) = err_of(&s);
        assert!(msg.contains("declares 18446744073709551615"), "{msg}");
    }

    #[test]
    fn structural_errors() {
        let (_, _, m) = err_of(&SMALL.replace("MOTION", "}\nMOTION"));
        assert!(m.contains("without a matching"), "{m}");
        let (_, _, m) = err_of(&SMALL.replace("\t}\n}\nMOTION", "\t}\nMOTION"));
        assert!(m.contains("was closed"), "{m}");
        let (l, c, m) = err_of(&SMALL.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"));
        assert_eq!((l, c), (9, 14));
        assert!(m.contains("found 'Wrotation'"), "{m}");
        let (_, _, m) = err_of(&SMALL.replace("CHANNELS 3 Z", "CHANNELS 9 Z"));
        assert!(m.contains("at most 6"), "{m}");
        let (_, _, m) = err_of("");
        assert!(m.contains("end of the file"), "{m}");
        let (_, _, m) = err_of(&SMALL.replace("Frame Time: 0.0083333", "Frame Time: -1"));
        assert!(
            m.contains("expected a frame time from 0.0001 to 10 seconds"),
            "{m}"
        );
        let (_, _, m) = err_of(&SMALL.replace("JOINT Left Leg", "JOINT Hips"));
        assert!(m.contains("used twice"), "{m}");
    }

    #[test]
    fn truncated_everywhere_never_panics() {
        for cut in 0..SMALL.len() {
            let _ = parse(&SMALL[..cut]);
        }
    }
}
