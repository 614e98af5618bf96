//! Output to stdout through [`outln!`]: a closed stdout (`langshape status DIR | head`) is the
//! reader being done, a [`StdoutClosed`] error that the caller returns and the CLI's `main`
//! ends on quietly with status 0; library code never exits the process.

/// Stdout was closed by its reader (a broken pipe): the command should stop, successfully.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("stdout was closed")]
pub struct StdoutClosed;

/// `println!` that returns a closed stdout as [`StdoutClosed`] from the enclosing function
/// (which must return a `Result` whose error converts from it). Work that matters never
/// depends on stdout: builds commit before they print their summary.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::output::write_line(format_args!($($arg)*))?
    };
}

/// Writes one line to stdout: a broken pipe is [`StdoutClosed`]; any other error is reported
/// on stderr and otherwise ignored (output is best effort; the results are already on disk).
pub fn write_line(args: std::fmt::Arguments<'_>) -> Result<(), StdoutClosed> {
    use std::io::Write as _;
    match writeln!(std::io::stdout().lock(), "{args}") {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(StdoutClosed),
        Err(e) => {
            eprintln!("langshape: cannot write to stdout: {e}");
            Ok(())
        }
    }
}
