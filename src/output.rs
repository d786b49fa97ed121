//! Output destinations: stdout, or a file that appears whole or not at all (written to a
//! temporary file beside it, renamed into place on success; DESIGN §6).

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use tempfile::NamedTempFile;

/// Where a table goes.
pub enum Output {
    Stdout(BufWriter<io::Stdout>),
    /// A regular file: written beside it, renamed onto it when complete.
    File {
        tmp: BufWriter<NamedTempFile>,
        path: PathBuf,
        /// The permissions of the file it replaces, if any.
        mode: Option<fs::Permissions>,
    },
    /// Something that is not a regular file (a pipe, a device): written directly.
    Direct {
        file: BufWriter<fs::File>,
        path: PathBuf,
    },
}

impl Output {
    /// `-` is stdout; a regular file (new or existing, through any symlinks) is created
    /// atomically on [`Output::finish`]; a pipe or device is written directly.
    pub fn create(path: &Path) -> Result<Output> {
        if path.as_os_str() == "-" || path == Path::new("/dev/stdout") {
            return Ok(Output::stdout());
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
        let path = path.as_path();
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let tmp = NamedTempFile::new_in(dir).with_context(|| {
            format!(
                "cannot create a temporary file in {} for {}",
                dir.display(),
                path.display()
            )
        })?;
        Ok(Output::File {
            tmp: BufWriter::with_capacity(1 << 16, tmp),
            path: path.to_path_buf(),
            mode,
        })
    }

    pub fn stdout() -> Output {
        Output::Stdout(BufWriter::with_capacity(1 << 16, io::stdout()))
    }

    /// Flushes, and for a file renames it into place.
    pub fn finish(self) -> Result<()> {
        match self {
            Output::Stdout(mut w) => w.flush().context("cannot write to stdout"),
            Output::File { tmp, path, mode } => {
                let tmp = tmp
                    .into_inner()
                    .map_err(|e| e.into_error())
                    .with_context(|| format!("cannot write {}", path.display()))?;
                tmp.as_file().sync_all().ok();
                let file = tmp
                    .persist(&path)
                    .map_err(|e| e.error)
                    .with_context(|| format!("cannot create {}", path.display()))?;
                // NamedTempFile is created 0600: a new output file gets the usual
                // permissions, a replaced one keeps its own.
                #[cfg(unix)]
                {
                    use std::os::unix::fs::PermissionsExt;
                    let _ = file.set_permissions(mode.unwrap_or_else(|| fs::Permissions::from_mode(0o644)));
                }
                drop(file);
                Ok(())
            }
            Output::Direct { mut file, path } => {
                file.flush().with_context(|| format!("cannot write {}", path.display()))
            }
        }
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

impl Write for Output {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self {
            Output::Stdout(w) => w.write(buf),
            Output::File { tmp, .. } => tmp.write(buf),
            Output::Direct { file, .. } => file.write(buf),
        }
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        match self {
            Output::Stdout(w) => w.write_all(buf),
            Output::File { tmp, .. } => tmp.write_all(buf),
            Output::Direct { file, .. } => file.write_all(buf),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match self {
            Output::Stdout(w) => w.flush(),
            Output::File { tmp, .. } => tmp.flush(),
            Output::Direct { file, .. } => file.flush(),
        }
    }
}
