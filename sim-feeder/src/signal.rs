//! SIGINT and SIGTERM for the commands that write files without iceoryx2 (`render`,
//! `dataset`, `import`): the default action kills the process where it stands and leaves a
//! `FILE.partial` behind; with [`install`], a signal sets a flag that the writers check between
//! frames ([`interrupted`]), so they stop, remove what they had written and exit 130.
//!
//! Commands that use iceoryx2 leave signals to it (its `Node::wait` reports them).

use std::sync::atomic::{AtomicBool, Ordering};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    // only an atomic store: async-signal-safe
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Routes SIGINT and SIGTERM to the flag. A second signal still only sets it: the writer stops
/// at the next frame either way.
#[allow(unsafe_code)] // signal(2)
pub fn install() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores to an atomic (async-signal-safe); signal(2) with a
        // valid function pointer has no other precondition.
        unsafe { libc::signal(sig, handler) };
    }
}

/// Whether SIGINT or SIGTERM arrived since [`install`].
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}
