//! Files for the readers and writers: errors that name the file, opening only regular
//! files, reading bounded spans, detached data kept inside its header's directory, and
//! atomic writes (a temporary file fsynced and renamed over the target).

use std::fmt::Display;
use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::{check_memory, Error, Result};

use super::*;

/// `s` with its control characters (ESC, CR, NUL, ...) written as `\xNN`, so that
/// text from a file cannot drive a terminal that shows the message.
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_control() {
            out.push_str(&format!("\\x{:02x}", c as u32));
        } else {
            out.push(c);
        }
    }
    out
}

/// A [`Error::Format`] naming the file.
pub(crate) fn bad(name: &str, msg: impl Display) -> Error {
    Error::Format(escape(&format!("{name}: {msg}")))
}

/// An [`Error::Unsupported`] naming the file.
pub(crate) fn unsupported(name: &str, msg: impl Display) -> Error {
    Error::Unsupported(escape(&format!("{name}: {msg}")))
}

/// An I/O error naming the file.
pub(crate) fn io_err(path: &Path, e: std::io::Error) -> Error {
    Error::Io(std::io::Error::new(
        e.kind(),
        escape(&format!("{}: {e}", path.display())),
    ))
}

/// What a file that is not a regular file is, for messages.
fn file_kind(t: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else {
        "a special file"
    }
}

/// The error for a path that is not a regular file; `what` follows the reason.
fn not_regular(path: &Path, t: std::fs::FileType, what: &str) -> Error {
    Error::Io(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        escape(&format!(
            "{} is not a regular file ({}){what}",
            path.display(),
            file_kind(t)
        )),
    ))
}

/// Opens a regular file for reading; returns it and its length. FIFOs, devices,
/// directories and sockets are refused without blocking: the file is opened with
/// `O_NONBLOCK` (a FIFO without a writer would block `open` forever), checked with
/// fstat, and only then made blocking again. Every reader opens files here.
pub(crate) fn open_regular(path: &Path) -> Result<(File, u64)> {
    let mut o = std::fs::OpenOptions::new();
    o.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY);
    }
    let f = o.open(path).map_err(|e| io_err(path, e))?;
    let m = f.metadata().map_err(|e| io_err(path, e))?;
    if !m.is_file() {
        return Err(not_regular(path, m.file_type(), ""));
    }
    #[cfg(unix)]
    {
        use rustix::fs::{fcntl_getfl, fcntl_setfl, OFlags};
        fcntl_getfl(&f)
            .and_then(|fl| fcntl_setfl(&f, fl - OFlags::NONBLOCK))
            .map_err(|e| io_err(path, e.into()))?;
    }
    Ok((f, m.len()))
}

/// Which bytes of a file to read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Span {
    /// The whole file.
    All,
    /// At most the first `n` bytes.
    Head(u64),
    /// At most the last `n` bytes.
    Tail(u64),
}

/// Reads a whole regular file (see [`open_regular`]: FIFOs, devices and directories
/// are refused), after checking its size against the memory limit. Reads no more
/// than the length the file had when opened.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    read_span(path, Span::All)
}

/// Reads the `span` of a regular file, checked against the memory limit first.
pub(crate) fn read_span(path: &Path, span: Span) -> Result<Vec<u8>> {
    let (f, len) = open_regular(path)?;
    read_opened(path, f, len, span)
}

/// Reads the `span` of `f`, a regular file of `len` bytes opened by [`open_regular`].
pub(crate) fn read_opened(path: &Path, mut f: File, len: u64, span: Span) -> Result<Vec<u8>> {
    let (start, n) = match span {
        Span::All => (0, len),
        Span::Head(n) => (0, n.min(len)),
        Span::Tail(n) => (len.saturating_sub(n), n.min(len)),
    };
    let what = || escape(&format!("reading {}", path.display()));
    let n_bytes = usize::try_from(n).unwrap_or(usize::MAX);
    check_memory(n_bytes, &what())?;
    let mut out = Vec::new();
    out.try_reserve_exact(n_bytes)
        .map_err(|_| Error::TooLarge(format!("{}: cannot allocate {n} bytes", what())))?;
    if start > 0 {
        f.seek(SeekFrom::Start(start))
            .map_err(|e| io_err(path, e))?;
    }
    f.take(n)
        .read_to_end(&mut out)
        .map_err(|e| io_err(path, e))?;
    Ok(out)
}

/// Writes a file atomically: a temporary file in the same directory, flushed and
/// fsynced, then renamed over `path` (the directory is fsynced too where possible).
/// On any error the temporary file is removed and an existing `path` is untouched.
/// An existing `path` must be a regular file, or a symbolic link to one (or to
/// nothing): the link's target is replaced and the link kept. Devices, FIFOs,
/// directories and sockets are refused.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut dyn Write) -> Result<()>) -> Result<()> {
    let target = save_target(path)?;
    commit(stage(&target, write)?, &target)
}

/// Writes a detached header and its data file: both are written to temporary files
/// and fsynced before either is renamed (data first, header last), so a failed write
/// leaves the old pair as it was and a reader never sees a header that names
/// unwritten data.
pub(crate) fn write_atomic_pair(data: (&Path, &[u8]), header: (&Path, &[u8])) -> Result<()> {
    let put = |(p, bytes): (&Path, &[u8])| {
        let target = save_target(p)?;
        let tmp = stage(&target, |w: &mut dyn Write| {
            w.write_all(bytes).map_err(|e| io_err(p, e))
        })?;
        Ok::<_, Error>((tmp, target))
    };
    let (d, dt) = put(data)?;
    let (h, ht) = put(header)?;
    commit(d, &dt)?;
    commit(h, &ht)
}

/// The directory a file is written in.
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The file a save to `path` replaces: `path`, or where the chain of symbolic links
/// at `path` ends. Refuses an existing target that is not a regular file.
fn save_target(path: &Path) -> Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(p),
            Err(e) => return Err(io_err(&p, e)),
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p).map_err(|e| io_err(&p, e))?;
                p = parent_dir(&p).join(to);
            }
            Ok(m) if m.is_file() => return Ok(p),
            Ok(m) => {
                return Err(not_regular(
                    &p,
                    m.file_type(),
                    "; btvol replaces only regular files",
                ))
            }
        }
    }
    Err(io_err(
        path,
        std::io::Error::other("too many levels of symbolic links"),
    ))
}

/// Prefix of btvol's temporary files: `.btvol-<pid>-<random>.tmp`.
const TMP_PREFIX: &str = ".btvol-";

/// Age after which any temporary file of btvol is stale.
const TMP_STALE: std::time::Duration = std::time::Duration::from_secs(3600);

/// The process id in the name of a btvol temporary file.
fn temp_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix(TMP_PREFIX)?.strip_suffix(".tmp")?;
    rest.split_once('-')?.0.parse().ok()
}

/// True unless process `pid` is known not to exist.
fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        use rustix::process::{test_kill_process, Pid};
        match i32::try_from(pid).ok().and_then(Pid::from_raw) {
            Some(p) => test_kill_process(p) != Err(rustix::io::Errno::SRCH),
            None => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Removes temporary files a crashed save left in `dir`: those of processes that no
/// longer run and any older than an hour. Errors are ignored.
fn remove_stale_temps(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(temp_pid) else {
            continue;
        };
        let Ok(m) = e.path().symlink_metadata() else {
            continue;
        };
        if m.is_dir() {
            continue;
        }
        let old = m
            .modified()
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > TMP_STALE);
        if old || !process_alive(pid) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Writes and fsyncs the temporary file for `path` (removed again when dropped).
fn stage(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> Result<()>,
) -> Result<tempfile::NamedTempFile> {
    let dir = parent_dir(path);
    remove_stale_temps(&dir);
    let prefix = format!("{TMP_PREFIX}{}-", std::process::id());
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    let perms = {
        use std::os::unix::fs::PermissionsExt;
        std::fs::metadata(path)
            .map(|m| m.permissions())
            .unwrap_or_else(|_| std::fs::Permissions::from_mode(0o644))
    };
    #[cfg(unix)]
    builder.permissions(perms);
    let mut tmp = builder.tempfile_in(&dir).map_err(|e| io_err(path, e))?;
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        write(&mut w)?;
        w.flush().map_err(|e| io_err(path, e))?;
    }
    tmp.as_file().sync_all().map_err(|e| io_err(path, e))?;
    Ok(tmp)
}

/// Renames a staged file over `path` and fsyncs the directory.
fn commit(tmp: tempfile::NamedTempFile, path: &Path) -> Result<()> {
    tmp.persist(path).map_err(|e| io_err(path, e.error))?;
    if let Ok(d) = File::open(parent_dir(path)) {
        // Makes the rename durable; not every platform can fsync a directory.
        let _ = d.sync_all();
    }
    Ok(())
}

/// A data file named by a detached header, relative to the header's directory.
pub(crate) fn sibling(header: &Path, file: &str) -> PathBuf {
    let p = Path::new(file);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        header.parent().unwrap_or(Path::new("")).join(p)
    }
}

/// True when `path` names a `.btv` file: by its extension, else (for a name no volume
/// format claims) by its magic bytes.
#[must_use]
pub fn is_btv_file(path: &Path) -> bool {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() == Some("btv") {
        return true;
    }
    if Format::from_path(path).is_some() {
        return false;
    }
    let mut magic = [0u8; 8];
    open_regular(path)
        .ok()
        .is_some_and(|(mut f, _)| f.read_exact(&mut magic).is_ok())
        && magic == btv::MAGIC
}

/// Fails unless `data` (which must exist) lies in the directory of `header` or below
/// it, both with symbolic links resolved.
fn check_inside(name: &str, header: &Path, data: &Path) -> Result<()> {
    let dir = parent_dir(header);
    let dir = dir.canonicalize().map_err(|e| io_err(&dir, e))?;
    let real = data.canonicalize().map_err(|e| io_err(data, e))?;
    if real.starts_with(&dir) {
        return Ok(());
    }
    Err(unsupported(
        name,
        format!(
            "data file {} lies outside the header's directory {} (allow it with \
             ReadOptions::allow_outside_dir, btvol --allow-detached-outside)",
            real.display(),
            dir.display()
        ),
    ))
}

/// Reads the data file `file` named by the header field `field` of the detached header
/// `header_path` of `name` (relative to its directory, and inside it unless
/// `allow_outside_dir`): the bytes of `span` and the data file's name. Lists of files
/// (`LIST`) and numbered file patterns (`name%03d.raw 1 10 1`) are not supported.
pub(crate) fn read_detached(
    name: &str,
    header_path: Option<&Path>,
    (field, file): (&str, &str),
    span: Span,
    allow_outside_dir: bool,
) -> Result<(Vec<u8>, String)> {
    if file.is_empty() {
        return Err(bad(name, format!("field '{field}' names no file")));
    }
    if file == "LIST" || file.starts_with("LIST ") || file.split_whitespace().count() > 1 {
        return Err(unsupported(
            name,
            format!("{field} form '{file}' is not supported"),
        ));
    }
    let Some(hp) = header_path else {
        return Err(bad(
            name,
            format!("names data file '{file}' but no directory is known"),
        ));
    };
    let p = sibling(hp, file);
    if !allow_outside_dir {
        check_inside(name, hp, &p)?;
    }
    Ok((read_span(&p, span)?, p.display().to_string()))
}
