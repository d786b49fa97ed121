//! Where tables go, and the promises about them (docs/design.md §6):
//!
//! - stdout, written through its own descriptor, so a closed stdout or a full disk is an
//!   error (Rust's `Stdout` silently swallows a closed descriptor);
//! - a regular file, which appears whole or not at all: written to a temporary file beside
//!   it and renamed into place on success; on SIGINT, SIGTERM or SIGHUP every temporary
//!   file still in flight is removed and the process exits 128 + the signal;
//! - a pipe or device, written in place;
//! - and never onto an input: [`Guard`] refuses an output that is the same file as an
//!   input, or as another output, by identity (device and inode, through links).

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::os::fd::AsFd;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result};
use tempfile::NamedTempFile;

use crate::commands::UsageError;
use crate::input::Source;

/// Temporary files being written: removed if a signal ends the process.
static IN_FLIGHT: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn in_flight() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    // A panic elsewhere while holding the lock leaves the list usable.
    IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner())
}

/// On SIGINT, SIGTERM or SIGHUP: remove the temporary files in flight (existing outputs
/// keep their old contents) and exit with 128 + the signal, as shells report it (130, 143,
/// 129). A watcher thread does it, so nothing unsafe runs in a signal handler.
pub fn clean_up_on_signals() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            // Holding the lock to the end: no rename can complete after the files go.
            let files = in_flight();
            for f in files.iter() {
                let _ = fs::remove_file(f);
            }
            std::process::exit(128 + sig);
        }
    });
}

/// stdout as a file of its own (a duplicate of descriptor 1). A stdout the shell closed
/// (`>&-`) is an error, not a table silently lost.
pub fn stdout_file() -> Result<File> {
    let fd = io::stdout()
        .as_fd()
        .try_clone_to_owned()
        .context("cannot write to stdout: it is closed")?;
    let file = File::from(fd);
    if opened_by_the_runtime(&file) {
        anyhow::bail!("cannot write to stdout: it is closed");
    }
    Ok(file)
}

/// Whether a standard descriptor is the /dev/null that Rust's runtime opens in place of
/// a closed one. The runtime opens it read-write; a shell's `>/dev/null` opens it
/// write-only, so the two can be told apart.
fn opened_by_the_runtime(file: &File) -> bool {
    use std::os::fd::AsRawFd;
    use std::os::unix::fs::FileTypeExt;
    let (Ok(m), Ok(null)) = (file.metadata(), fs::metadata("/dev/null")) else {
        return false;
    };
    if !(m.file_type().is_char_device() && m.rdev() == null.rdev()) {
        return false;
    }
    // SAFETY: F_GETFL on a descriptor this function owns; it reads flags only.
    let flags = unsafe { libc::fcntl(file.as_raw_fd(), libc::F_GETFL) };
    flags >= 0 && flags & libc::O_ACCMODE == libc::O_RDWR
}

/// Whether an output path means stdout: `-` (and `/dev/stdout`, which is whatever
/// descriptor 1 is). The one place that says so.
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-" || path == Path::new("/dev/stdout")
}

/// Where a table goes.
pub enum Output {
    /// stdout; `alive` turns false when its reader went away (`| head`), after which the
    /// other outputs are still completed.
    Stdout { w: BufWriter<File>, alive: bool },
    /// A regular file: written beside it, renamed onto it when complete.
    File {
        tmp: BufWriter<NamedTempFile>,
        path: PathBuf,
        /// The permissions of the file it replaces, if any.
        mode: Option<fs::Permissions>,
        registered: Registered,
    },
    /// Something that is not a regular file (a pipe, a device): written directly.
    Direct { file: BufWriter<File>, path: PathBuf },
}

impl Output {
    /// `-` is stdout; a regular file (new or existing, through any symlinks) is created
    /// atomically on [`Output::finish`]; a pipe or device is written directly.
    pub fn create(path: &Path) -> Result<Output> {
        if is_stdout(path) {
            return Output::stdout();
        }
        // A pipe or device, or a path into /dev or /proc (/dev/stdout is whatever fd 1 is,
        // perhaps a file opened for appending), is written directly, never replaced.
        let meta = fs::metadata(path).ok();
        if meta.as_ref().is_some_and(|m| m.is_dir()) {
            anyhow::bail!("cannot write {}: it is a directory", path.display());
        }
        if meta.as_ref().is_some_and(|m| !m.is_file()) || path.starts_with("/dev") || path.starts_with("/proc") {
            // Appending: through /dev/fd/N a file opened by the shell keeps what it holds.
            let file = fs::OpenOptions::new()
                .append(true)
                .create(true)
                .open(path)
                .with_context(|| format!("cannot write {}", path.display()))?;
            return Ok(Output::Direct {
                file: BufWriter::with_capacity(1 << 16, file),
                path: path.to_path_buf(),
            });
        }
        let path = resolve_links(path)?;
        // A file that is replaced keeps its permissions.
        let mode = meta.map(|m| m.permissions());
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let name = path
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        // Registered before it exists, so a signal between creation and registration
        // cannot leave it behind.
        let mut files = in_flight();
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}.ulmd-"))
            .suffix(".tmp")
            .tempfile_in(dir)
            .with_context(|| {
                format!(
                    "cannot create a temporary file in {} for {}",
                    dir.display(),
                    path.display()
                )
            })?;
        files.push(tmp.path().to_path_buf());
        drop(files);
        let registered = Registered(tmp.path().to_path_buf());
        Ok(Output::File {
            tmp: BufWriter::with_capacity(1 << 16, tmp),
            path,
            mode,
            registered,
        })
    }

    pub fn stdout() -> Result<Output> {
        Ok(Output::Stdout {
            w: BufWriter::with_capacity(1 << 16, stdout_file()?),
            alive: true,
        })
    }

    /// Whether this output still takes data (false: stdout whose reader went away).
    pub fn alive(&self) -> bool {
        !matches!(self, Output::Stdout { alive: false, .. })
    }

    /// Writes a chunk. A closed pipe on stdout ends only the stdout table: it returns Ok
    /// and [`Output::alive`] turns false; any other error is returned with the output named.
    pub fn put(&mut self, buf: &[u8]) -> Result<()> {
        match self {
            Output::Stdout { w, alive } => {
                if !*alive {
                    return Ok(());
                }
                match w.write_all(buf) {
                    Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
                        *alive = false;
                        Ok(())
                    }
                    r => r.context("cannot write to stdout"),
                }
            }
            Output::File { tmp, path, .. } => tmp
                .write_all(buf)
                .with_context(|| format!("cannot write {}", path.display())),
            Output::Direct { file, path } => file
                .write_all(buf)
                .with_context(|| format!("cannot write {}", path.display())),
        }
    }

    /// Hands what was written on now (a live pipe): stdout, pipes and devices are flushed;
    /// a file through a temporary file is not, since it appears whole at the end anyway.
    pub fn flush(&mut self) -> Result<()> {
        match self {
            Output::Stdout { w, alive } if *alive => match w.flush() {
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
                    *alive = false;
                    Ok(())
                }
                r => r.context("cannot write to stdout"),
            },
            Output::Direct { file, path } => file.flush().with_context(|| format!("cannot write {}", path.display())),
            _ => Ok(()),
        }
    }

    /// Flushes, and for a file renames it into place.
    pub fn finish(self) -> Result<()> {
        match self {
            Output::Stdout { alive: false, .. } => Ok(()),
            Output::Stdout { mut w, .. } => match w.flush() {
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
                r => r.context("cannot write to stdout"),
            },
            Output::File {
                tmp,
                path,
                mode,
                registered,
            } => {
                let tmp = tmp
                    .into_inner()
                    .map_err(|e| e.into_error())
                    .with_context(|| format!("cannot write {}", path.display()))?;
                tmp.as_file()
                    .sync_all()
                    .with_context(|| format!("cannot write {}", path.display()))?;
                // Under the lock: a signal either comes first (the file is removed and the
                // old output stays) or after the rename (the new output is whole).
                let mut files = in_flight();
                let persisted = tmp.persist(&path).map_err(|e| e.error);
                files.retain(|f| *f != registered.0);
                drop(files);
                drop(registered);
                let file = persisted.with_context(|| format!("cannot create {}", path.display()))?;
                // A temporary file is created 0600: a new output file gets the usual
                // permissions, a replaced one keeps its own.
                {
                    use std::os::unix::fs::PermissionsExt;
                    let _ = file.set_permissions(mode.unwrap_or_else(|| fs::Permissions::from_mode(0o644)));
                }
                Ok(())
            }
            Output::Direct { mut file, path } => {
                file.flush().with_context(|| format!("cannot write {}", path.display()))
            }
        }
    }
}

/// A temporary file's place in the in-flight list, left when it is dropped (an output
/// abandoned on an error: `NamedTempFile` removes the file itself).
pub struct Registered(PathBuf);

impl Drop for Registered {
    fn drop(&mut self) {
        in_flight().retain(|f| *f != self.0);
    }
}

/// Follows symlinks (also a dangling one, to the file it names), so the rename replaces
/// the file and not the link.
pub fn resolve_links(path: &Path) -> Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = fs::read_link(&p).with_context(|| format!("cannot follow the link {}", p.display()))?;
                p = match p.parent() {
                    Some(dir) if target.is_relative() => dir.join(target),
                    _ => target,
                };
            }
            _ => return Ok(p),
        }
    }
    anyhow::bail!("cannot write {}: too many levels of symbolic links", path.display())
}

/// What makes two paths the same file.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Identity {
    /// An existing file: device and inode.
    Inode(u64, u64),
    /// A file still to be created: its directory's device and inode, and its name.
    New(u64, u64, std::ffi::OsString),
}

fn identity_of_meta(m: &fs::Metadata) -> Identity {
    Identity::Inode(m.dev(), m.ino())
}

/// The identity of a path through links; `None` when neither it nor its directory exists
/// (creating it will fail with its own message).
fn identity(path: &Path) -> Option<Identity> {
    if let Ok(m) = fs::metadata(path) {
        return Some(identity_of_meta(&m));
    }
    let p = resolve_links(path).ok()?;
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let m = fs::metadata(dir).ok()?;
    Some(Identity::New(m.dev(), m.ino(), p.file_name()?.to_os_string()))
}

/// The identity of a descriptor when it is a regular file (a pipe or terminal cannot be
/// overwritten, and the same pipe on both sides is not ours to judge).
fn fd_file_identity(fd: std::os::fd::BorrowedFd<'_>) -> Option<Identity> {
    let f = File::from(fd.try_clone_to_owned().ok()?);
    let m = f.metadata().ok()?;
    m.is_file().then(|| identity_of_meta(&m))
}

/// Checks, before anything is written, that no output is an input or another output.
#[derive(Debug, Default)]
pub struct Guard {
    inputs: Vec<(String, Identity)>,
    outputs: Vec<(String, Identity)>,
}

impl Guard {
    pub fn new() -> Guard {
        Guard::default()
    }

    /// An input: a file, or stdin (the file behind it, if it is one).
    pub fn input(&mut self, source: &Source) -> &mut Guard {
        let found = match source {
            Source::Stdin => fd_file_identity(io::stdin().as_fd()).map(|i| ("stdin".to_string(), i)),
            Source::File(path) => fs::metadata(path)
                .ok()
                .map(|m| (path.display().to_string(), identity_of_meta(&m))),
        };
        self.inputs.extend(found);
        self
    }

    /// An output file; `-` is stdout (the file behind it, if it is one).
    pub fn output(&mut self, path: &Path) -> &mut Guard {
        let found = if is_stdout(path) {
            fd_file_identity(io::stdout().as_fd()).map(|i| ("stdout".to_string(), i))
        } else {
            identity(path).map(|i| (path.display().to_string(), i))
        };
        self.outputs.extend(found);
        self
    }

    /// A usage error naming the pair when an output is an input or another output.
    pub fn check(&self) -> Result<()> {
        for (k, (out, id)) in self.outputs.iter().enumerate() {
            if let Some((inp, _)) = self.inputs.iter().find(|(_, i)| i == id) {
                let what = if inp == out {
                    format!("{out} is both an input and an output")
                } else {
                    format!("the output {out} is the input {inp} (the same file)")
                };
                return Err(UsageError(format!("{what}; writing it would destroy the input")).into());
            }
            if let Some((other, _)) = self.outputs[..k].iter().find(|(_, i)| i == id) {
                let what = if other == out {
                    format!("{out} is given for two outputs")
                } else {
                    format!("the outputs {other} and {out} are the same file")
                };
                return Err(UsageError(format!("{what}; one table would be lost")).into());
            }
        }
        Ok(())
    }
}
