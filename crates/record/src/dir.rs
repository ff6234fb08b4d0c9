//! Where a server may write the recordings its requests ask for: one configured directory,
//! plain relative names inside it, never an existing file, never through a symbolic link
//! out of it. The one place of that policy (the controller's Follow and the planner's
//! Navigate both use it); the reasoning: docs/tools.md, "Server-side recordings".

use std::fs::{File, OpenOptions};
use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use crate::{RecordError, Recorder, Result};

/// The longest `recording_path` taken (bytes).
pub const MAX_NAME_BYTES: usize = 1024;

/// A service's recording setting: a directory its requests' recordings go into, or off.
///
/// `setting` names how an operator turns recordings on (e.g. `controller.recording_dir
/// (RUMBO_CONTROLLER_RECORDING_DIR)`), for the refusal of a request while they are off.
#[derive(Debug, Clone)]
pub struct Recordings {
    /// The canonical directory; `None`: recordings are off.
    root: Option<PathBuf>,
    setting: String,
}

/// A request's recording, checked and not yet created: [`Target::create`] makes the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Target {
    /// The name as the request gave it.
    name: String,
    /// The canonical recording directory.
    root: PathBuf,
    /// The name's directory inside `root` (relative; empty for `root` itself).
    subdir: PathBuf,
    /// The file's last component.
    file: String,
}

impl Recordings {
    /// Recordings off: every request that asks for one is refused with
    /// [`RecordError::Off`], which names `setting`.
    pub fn off(setting: impl Into<String>) -> Recordings {
        Recordings {
            root: None,
            setting: setting.into(),
        }
    }

    /// Recordings into `dir`, created if missing (with its parents) and resolved to its
    /// canonical path; an empty `dir` is [`Recordings::off`].
    ///
    /// Errors: `dir` cannot be created or resolved, or is not a directory.
    pub fn open(dir: &str, setting: impl Into<String>) -> Result<Recordings> {
        let setting = setting.into();
        if dir.is_empty() {
            return Ok(Recordings::off(setting));
        }
        let io = |source| RecordError::Io {
            path: dir.to_owned(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        let root = std::fs::canonicalize(dir).map_err(io)?;
        if !root.is_dir() {
            return Err(RecordError::Path {
                path: dir.to_owned(),
                message: "is not a directory".into(),
            });
        }
        Ok(Recordings {
            root: Some(root),
            setting,
        })
    }

    /// The canonical recording directory; `None` while recordings are off.
    pub fn dir(&self) -> Option<&Path> {
        self.root.as_deref()
    }

    /// Checks a request's `recording_path`: empty asks for none (`Ok(None)`); anything
    /// else must be a plain relative name (no `/` at the start or end, no empty, `.` or
    /// `..` component, no NUL, at most [`MAX_NAME_BYTES`]) whose directory exists inside
    /// the recording directory once symbolic links are resolved, and which names nothing
    /// yet (not a file, a directory or a symbolic link).
    ///
    /// Errors: [`RecordError::Off`] while recordings are off; [`RecordError::Name`] for a
    /// name outside the policy; [`RecordError::Io`] when the directory cannot be read.
    pub fn check(&self, name: &str) -> Result<Option<Target>> {
        if name.is_empty() {
            return Ok(None);
        }
        let Some(root) = &self.root else {
            return Err(RecordError::Off {
                setting: self.setting.clone(),
            });
        };
        let components = plain_components(name)?;
        let (file, dirs) = components.split_last().expect("a non-empty name");
        let target = Target {
            name: name.to_owned(),
            root: root.clone(),
            subdir: dirs.iter().collect(),
            file: (*file).to_owned(),
        };
        target.verify()?;
        Ok(Some(target))
    }
}

/// The components of a plain relative name, or why it is not one.
fn plain_components(name: &str) -> Result<Vec<&str>> {
    let bad = |message: &str| RecordError::Name {
        name: name.to_owned(),
        message: message.to_owned(),
    };
    if name.len() > MAX_NAME_BYTES {
        return Err(bad(&format!(
            "is longer than {MAX_NAME_BYTES} bytes; give a short name relative to the recording directory"
        )));
    }
    if name.contains('\0') {
        return Err(bad("contains a NUL character"));
    }
    if name.starts_with('/') {
        return Err(bad(
            "is an absolute path; give a plain name relative to the server's recording directory (e.g. run-1.mcap)",
        ));
    }
    if name.ends_with('/') {
        return Err(bad("names a directory, not a file"));
    }
    let components: Vec<&str> = name.split('/').collect();
    for c in &components {
        match *c {
            ".." => {
                return Err(bad(
                    "has a '..' component; a recording stays inside the recording directory",
                ));
            }
            "." => return Err(bad("has a '.' component; give a plain relative name")),
            "" => return Err(bad("has an empty component ('//')")),
            _ => {}
        }
    }
    Ok(components)
}

impl Target {
    /// The name as the request gave it.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Where the file goes: the canonical recording directory joined with the name.
    pub fn path(&self) -> PathBuf {
        self.root.join(&self.subdir).join(&self.file)
    }

    /// The name's directory, canonical, if it is inside the recording directory; else why
    /// not.
    fn parent(&self) -> Result<PathBuf> {
        let bad = |message: String| RecordError::Name {
            name: self.name.clone(),
            message,
        };
        let joined = self.root.join(&self.subdir);
        let parent = match std::fs::canonicalize(&joined) {
            Ok(p) => p,
            Err(e) if e.kind() == ErrorKind::NotFound => {
                return Err(bad(format!(
                    "its directory {:?} does not exist in the recording directory (the server creates no directories)",
                    self.subdir.display().to_string()
                )));
            }
            Err(source) => {
                return Err(RecordError::Io {
                    path: self.name.clone(),
                    source,
                });
            }
        };
        if !parent.starts_with(&self.root) {
            return Err(bad(
                "leaves the recording directory through a symbolic link".into(),
            ));
        }
        if !parent.is_dir() {
            return Err(bad(format!(
                "{:?} is not a directory",
                self.subdir.display().to_string()
            )));
        }
        Ok(parent)
    }

    /// The directory is inside the recording directory and the name is free.
    fn verify(&self) -> Result<PathBuf> {
        let path = self.parent()?.join(&self.file);
        let bad = |message: &str| RecordError::Name {
            name: self.name.clone(),
            message: message.to_owned(),
        };
        match std::fs::symlink_metadata(&path) {
            Ok(m) if m.file_type().is_symlink() => Err(bad(
                "is a symbolic link; a recording never follows one (choose another name)",
            )),
            Ok(m) if m.is_dir() => Err(bad("is a directory")),
            Ok(_) => Err(bad(
                "already exists; a recording never replaces a file (choose another name)",
            )),
            Err(e) if e.kind() == ErrorKind::NotFound => Ok(path),
            Err(source) => Err(RecordError::Io {
                path: self.name.clone(),
                source,
            }),
        }
    }

    /// Creates the file, checking the policy again first (the directory may have changed
    /// since [`Recordings::check`]), with `create_new`: an `O_CREAT | O_EXCL` open, which
    /// fails on any existing name, a dangling symbolic link included, so nothing is ever
    /// replaced and no link is followed at the last component.
    pub fn create_file(&self) -> Result<(File, PathBuf)> {
        let path = self.verify()?;
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(file) => Ok((file, path)),
            Err(e) if e.kind() == ErrorKind::AlreadyExists => Err(RecordError::Name {
                name: self.name.clone(),
                message: "already exists; a recording never replaces a file (choose another name)"
                    .into(),
            }),
            Err(source) => Err(RecordError::Io {
                path: self.name.clone(),
                source,
            }),
        }
    }

    /// Creates the file ([`Target::create_file`]) and starts a recording into it.
    pub fn create(&self) -> Result<Recorder> {
        let (file, path) = self.create_file()?;
        Recorder::from_file(file, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lab() -> (tempfile::TempDir, Recordings) {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("recordings");
        let r = Recordings::open(root.to_str().unwrap(), "test.recording_dir").unwrap();
        (dir, r)
    }

    fn refused(r: &Recordings, name: &str) -> String {
        match r.check(name) {
            Err(e @ RecordError::Name { .. }) => e.to_string(),
            other => panic!("{name:?}: {other:?}"),
        }
    }

    #[test]
    fn a_plain_name_lands_inside_the_directory() {
        let (_tmp, r) = lab();
        let t = r.check("run-1.mcap").unwrap().unwrap();
        assert_eq!(t.path(), r.dir().unwrap().join("run-1.mcap"));
        let mut rec = t.create().unwrap();
        rec.record_pose(0.1, &crate::Pose2::default());
        let summary = rec.finish().unwrap();
        assert_eq!(summary.path, r.dir().unwrap().join("run-1.mcap"));
        assert!(std::fs::metadata(&summary.path).unwrap().len() > 0);
        // Empty: no recording.
        assert!(r.check("").unwrap().is_none());
    }

    #[test]
    fn no_directory_configured_refuses_every_name_and_says_how() {
        let r = Recordings::off("controller.recording_dir (RUMBO_CONTROLLER_RECORDING_DIR)");
        assert!(r.check("").unwrap().is_none());
        let e = r.check("run.mcap").unwrap_err();
        assert!(matches!(e, RecordError::Off { .. }), "{e:?}");
        let text = e.to_string();
        assert!(text.contains("no recording directory"), "{text}");
        assert!(text.contains("RUMBO_CONTROLLER_RECORDING_DIR"), "{text}");
        let empty = Recordings::open("", "x").unwrap();
        assert!(empty.dir().is_none());
    }

    #[test]
    fn absolute_paths_and_climbing_out_are_refused_naming_the_value() {
        let (tmp, r) = lab();
        let victim = tmp.path().join("victim.txt");
        std::fs::write(&victim, "precious").unwrap();
        let e = refused(&r, victim.to_str().unwrap());
        assert!(e.contains("absolute"), "{e}");
        assert!(e.contains("victim.txt"), "the value: {e}");
        let e = refused(&r, "../victim.txt");
        assert!(e.contains("'..'"), "{e}");
        let e = refused(&r, "../../../etc/passwd");
        assert!(e.contains("\"../../../etc/passwd\""), "{e}");
        refused(&r, "a/../b.mcap");
        refused(&r, "./run.mcap");
        refused(&r, "a//b.mcap");
        refused(&r, "sub/");
        refused(&r, "bad\0name");
        refused(&r, &"x".repeat(MAX_NAME_BYTES + 1));
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    }

    #[test]
    fn an_existing_file_is_never_replaced() {
        let (_tmp, r) = lab();
        let existing = r.dir().unwrap().join("old.mcap");
        std::fs::write(&existing, "old").unwrap();
        let e = refused(&r, "old.mcap");
        assert!(e.contains("already exists"), "{e}");
        // Checked, then taken by someone else before the create: still refused.
        let t = r.check("late.mcap").unwrap().unwrap();
        std::fs::write(r.dir().unwrap().join("late.mcap"), "theirs").unwrap();
        let e = t.create().unwrap_err();
        assert!(e.to_string().contains("already exists"), "{e}");
        assert_eq!(
            std::fs::read_to_string(r.dir().unwrap().join("late.mcap")).unwrap(),
            "theirs"
        );
        assert_eq!(std::fs::read_to_string(&existing).unwrap(), "old");
        // A directory is not a file name either.
        std::fs::create_dir(r.dir().unwrap().join("d")).unwrap();
        assert!(refused(&r, "d").contains("is a directory"));
    }

    #[cfg(unix)]
    #[test]
    fn symbolic_links_never_lead_out() {
        use std::os::unix::fs::symlink;
        let (tmp, r) = lab();
        let root = r.dir().unwrap().to_path_buf();
        let outside = tmp.path().join("outside");
        std::fs::create_dir(&outside).unwrap();
        let victim = outside.join("victim.txt");
        std::fs::write(&victim, "precious").unwrap();

        // A directory link pointing out of the recording directory.
        symlink(&outside, root.join("out")).unwrap();
        let e = refused(&r, "out/new.mcap");
        assert!(e.contains("symbolic link"), "{e}");
        refused(&r, "out/victim.txt");
        // A file link, to an existing file or to none (dangling).
        symlink(&victim, root.join("link.mcap")).unwrap();
        assert!(refused(&r, "link.mcap").contains("symbolic link"));
        symlink(outside.join("nothing-yet"), root.join("dangling.mcap")).unwrap();
        assert!(refused(&r, "dangling.mcap").contains("symbolic link"));
        // A file link planted between the check and the create is not followed either.
        let t = r.check("planted.mcap").unwrap().unwrap();
        symlink(outside.join("planted"), root.join("planted.mcap")).unwrap();
        assert!(t.create().is_err());
        assert!(!outside.join("planted").exists());
        // A directory swapped for a link out after the check: the create checks again.
        std::fs::create_dir(root.join("swap")).unwrap();
        let t = r.check("swap/x.mcap").unwrap().unwrap();
        std::fs::remove_dir(root.join("swap")).unwrap();
        symlink(&outside, root.join("swap")).unwrap();
        let e = t.create().unwrap_err();
        assert!(e.to_string().contains("symbolic link"), "{e}");
        assert!(!outside.join("x.mcap").exists());
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");

        // A link that stays inside is only a name for a directory inside: allowed.
        std::fs::create_dir(root.join("real")).unwrap();
        symlink(root.join("real"), root.join("alias")).unwrap();
        let t = r.check("alias/in.mcap").unwrap().unwrap();
        t.create().unwrap().finish().unwrap();
        assert!(root.join("real/in.mcap").is_file());
    }

    #[cfg(unix)]
    #[test]
    fn a_recording_directory_that_is_a_link_is_resolved_once() {
        use std::os::unix::fs::symlink;
        let tmp = tempfile::tempdir().unwrap();
        let real = tmp.path().join("real");
        std::fs::create_dir(&real).unwrap();
        symlink(&real, tmp.path().join("link")).unwrap();
        let r = Recordings::open(tmp.path().join("link").to_str().unwrap(), "x").unwrap();
        assert_eq!(r.dir().unwrap(), std::fs::canonicalize(&real).unwrap());
        let t = r.check("a.mcap").unwrap().unwrap();
        t.create().unwrap().finish().unwrap();
        assert!(real.join("a.mcap").is_file());
    }

    #[test]
    fn nested_names_need_an_existing_directory_inside() {
        let (_tmp, r) = lab();
        let e = refused(&r, "a/b.mcap");
        assert!(e.contains("does not exist"), "{e}");
        assert!(!r.dir().unwrap().join("a").exists(), "no directory created");
        std::fs::create_dir_all(r.dir().unwrap().join("a")).unwrap();
        let t = r.check("a/b.mcap").unwrap().unwrap();
        assert_eq!(t.path(), r.dir().unwrap().join("a/b.mcap"));
        t.create().unwrap().finish().unwrap();
        // A file used as a directory.
        std::fs::write(r.dir().unwrap().join("f"), "").unwrap();
        refused(&r, "f/x.mcap");
    }

    #[test]
    fn a_recording_directory_is_created_and_must_be_a_directory() {
        let tmp = tempfile::tempdir().unwrap();
        let deep = tmp.path().join("x/y/z");
        let r = Recordings::open(deep.to_str().unwrap(), "s").unwrap();
        assert!(deep.is_dir());
        assert_eq!(r.dir().unwrap(), std::fs::canonicalize(&deep).unwrap());
        let file = tmp.path().join("file");
        std::fs::write(&file, "").unwrap();
        assert!(Recordings::open(file.to_str().unwrap(), "s").is_err());
    }
}
