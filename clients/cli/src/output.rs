//! The command's standard output. A reader that closes the pipe early (`rumbo plan --json |
//! head -1`) ends the command quietly: a write then fails with [`OutputClosed`], which
//! unwinds like any error (children stopped, files finished) and `main` turns into exit 0.

use std::fmt;
use std::io::{ErrorKind, Write};

/// Standard output was closed by its reader (a broken pipe).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct OutputClosed;

impl fmt::Display for OutputClosed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("standard output was closed")
    }
}

impl std::error::Error for OutputClosed {}

/// Whether `err` (or any error in its chain) is [`OutputClosed`].
pub(crate) fn is_closed(err: &anyhow::Error) -> bool {
    err.chain().any(|e| e.is::<OutputClosed>())
}

/// Writes to standard output (what [`outln!`] and [`out!`] call).
pub(crate) fn write(args: fmt::Arguments<'_>) -> anyhow::Result<()> {
    let mut stdout = std::io::stdout().lock();
    match stdout.write_fmt(args) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == ErrorKind::BrokenPipe => Err(OutputClosed.into()),
        Err(e) => Err(anyhow::Error::new(e).context("cannot write to standard output")),
    }
}

/// `println!` that returns an error instead of panicking (a closed pipe is [`OutputClosed`]).
macro_rules! outln {
    () => {
        $crate::output::write(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::output::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that returns an error instead of panicking (a closed pipe is [`OutputClosed`]).
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::output::write(format_args!($($arg)*))
    };
}

pub(crate) use {out, outln};
