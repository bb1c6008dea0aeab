//! How a run ends, whatever happens: interrupts, panics and the temporary files of results.
//!
//! - **Interrupts.** [`install_signal_handlers`] (called by the command line) turns the first
//!   SIGINT (Ctrl-C) or SIGTERM into a flag that the stepping loops read at every step
//!   boundary ([`interrupt`]): a run then stops and finishes its files as a valid result
//!   with `"status": "interrupted"`, and the process exits with `128 + signal` (130 or
//!   143). A second signal removes every temporary file still open and quits at once.
//! - **Panics.** A panic is a bug, never a result: [`install_panic_hook`] makes one print a
//!   single line `internal error: <message> (scene <name>, step <k>)` (no backtrace unless
//!   `RUST_BACKTRACE` is set), remove every temporary file and exit with code 1. A thread
//!   that should go on after a panic (a sweep's worker, which records the point as `failed`)
//!   asks for [`PanicPolicy::Record`]; the panic then unwinds to its `catch_unwind` and its
//!   message is kept for [`take_panic_message`].
//! - **Temporary files.** Results are written under temporary names and renamed into place
//!   when done; every such file is registered here ([`register_partial`]) while it exists, so
//!   that an exit on a panic or a second signal leaves none behind.

use std::cell::{Cell, RefCell};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

/// The first interrupting signal received (0: none).
static INTERRUPT: AtomicI32 = AtomicI32::new(0);

/// Set by the first panic that exits the process.
static EXITING: AtomicBool = AtomicBool::new(false);

/// Temporary files that exist now.
static PARTIALS: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

/// SIGINT's number (Ctrl-C): exit code 130.
pub const SIGINT: i32 = 2;
/// SIGTERM's number: exit code 143.
pub const SIGTERM: i32 = 15;

/// The signal that asked the process to stop, if any (`SIGINT` or `SIGTERM`).
pub fn interrupt() -> Option<i32> {
    match INTERRUPT.load(Ordering::Relaxed) {
        0 => None,
        s => Some(s),
    }
}

/// Asks every stepping loop to stop as if `signal` had arrived (tests, embedding programs).
pub fn request_interrupt(signal: i32) {
    INTERRUPT.store(signal, Ordering::Relaxed);
}

/// Clears a request to stop (tests).
pub fn clear_interrupt() {
    INTERRUPT.store(0, Ordering::Relaxed);
}

/// The exit code of a process stopped by `signal`: `128 + signal`.
pub fn exit_code(signal: i32) -> u8 {
    (128 + signal).clamp(0, 255) as u8
}

/// Handles SIGINT and SIGTERM: the first sets the flag read by [`interrupt`]; a second
/// removes the temporary files and exits at once with `128 + signal`.
pub fn install_signal_handlers() -> std::io::Result<()> {
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    std::thread::Builder::new().name("signals".into()).spawn(move || {
        for signal in signals.forever() {
            if INTERRUPT.compare_exchange(0, signal, Ordering::Relaxed, Ordering::Relaxed).is_err() {
                remove_partials_and_exit(i32::from(exit_code(signal)));
            }
        }
    })?;
    Ok(())
}

/// Registers a temporary file that exists until it is renamed into place or removed.
pub fn register_partial(path: &Path) {
    if let Ok(mut set) = PARTIALS.lock() {
        set.insert(path.to_path_buf());
    }
}

/// Forgets a temporary file (renamed into place or removed).
pub fn unregister_partial(path: &Path) {
    if let Ok(mut set) = PARTIALS.lock() {
        set.remove(path);
    }
}

/// Removes every registered temporary file and exits with `code`, holding the registry so
/// that no thread can make another one meanwhile.
pub fn remove_partials_and_exit(code: i32) -> ! {
    let guard = PARTIALS.lock();
    if let Ok(set) = &guard {
        for p in set.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
    std::process::exit(code)
}

/// Writes `target` through the temporary file `temp`: `write` fills `temp`, which is then
/// renamed into place; `temp` is registered while it exists and removed on any error. The
/// error names the path and what was being done.
pub fn write_through(
    temp: &Path,
    target: &Path,
    write: impl FnOnce(&Path) -> std::io::Result<()>,
) -> Result<(), (PathBuf, &'static str, std::io::Error)> {
    register_partial(temp);
    let result = write(temp)
        .map_err(|e| (temp.to_path_buf(), "write", e))
        .and_then(|()| std::fs::rename(temp, target).map_err(|e| (target.to_path_buf(), "rename into place", e)));
    if result.is_err() {
        let _ = std::fs::remove_file(temp);
    }
    unregister_partial(temp);
    result
}

/// What a panic on this thread does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PanicPolicy {
    /// Print the one-line internal error, remove the temporary files, exit 1.
    Exit,
    /// Keep the message (for [`take_panic_message`]) and unwind to the thread's
    /// `catch_unwind`.
    Record,
}

thread_local! {
    static POLICY: Cell<PanicPolicy> = const { Cell::new(PanicPolicy::Exit) };
    static CONTEXT: RefCell<String> = const { RefCell::new(String::new()) };
    static STEP: Cell<Option<u64>> = const { Cell::new(None) };
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Sets what a panic on this thread does.
pub fn set_panic_policy(policy: PanicPolicy) {
    POLICY.with(|p| p.set(policy));
}

/// Names what this thread is running (the scene), for the internal error's line.
pub fn set_context(scene: &str) {
    CONTEXT.with(|c| {
        let mut c = c.borrow_mut();
        c.clear();
        c.push_str(scene);
    });
    STEP.with(|s| s.set(None));
}

/// The step this thread is running, for the internal error's line.
pub fn set_step(step: u64) {
    STEP.with(|s| s.set(Some(step)));
}

/// The message of the last panic on this thread under [`PanicPolicy::Record`], if any.
pub fn take_panic_message() -> Option<String> {
    LAST_PANIC.with(|m| m.borrow_mut().take())
}

/// The one line describing a panic: `internal error: <message> (scene <name>, step <k>)`.
pub fn internal_error_line(message: &str) -> String {
    let scene = CONTEXT.with(|c| c.borrow().clone());
    let step = STEP.with(|s| s.get());
    let mut place = Vec::new();
    if !scene.is_empty() {
        place.push(format!("scene {scene}"));
    }
    if let Some(k) = step {
        place.push(format!("step {k}"));
    }
    if place.is_empty() {
        format!("internal error: {message}")
    } else {
        format!("internal error: {message} ({})", place.join(", "))
    }
}

/// A panic's payload as text, with where it happened.
fn describe(info: &std::panic::PanicHookInfo<'_>) -> String {
    let payload = info.payload();
    let text = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".into());
    let text = text.replace(['\n', '\r'], " ");
    match info.location() {
        Some(l) => format!("{text} at {}:{}", l.file(), l.line()),
        None => text,
    }
}

/// Installs the hook that turns panics into one-line internal errors (see the module docs).
pub fn install_panic_hook() {
    let default = std::panic::take_hook();
    let backtrace = std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0");
    std::panic::set_hook(Box::new(move |info| {
        let message = describe(info);
        match POLICY.with(|p| p.get()) {
            PanicPolicy::Record => LAST_PANIC.with(|m| *m.borrow_mut() = Some(message)),
            PanicPolicy::Exit => {
                // One line, however many threads panic at once: the first reports and exits,
                // the others wait for the exit.
                if EXITING.swap(true, Ordering::SeqCst) {
                    loop {
                        std::thread::park();
                    }
                }
                if backtrace {
                    default(info);
                }
                eprintln!("{}", internal_error_line(&message));
                remove_partials_and_exit(1);
            }
        }
    }));
}
