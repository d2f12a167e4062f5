//! The real binary in a pseudo-terminal, as a person would use it: start the TUI, change
//! alpha_rho and watch the solver report it, restart at another resolution, quit; then the
//! terminal is restored and both recordings are complete.

use std::io::{Read, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const COLS: u16 = 140;
const ROWS: u16 = 45;

fn openpty() -> (OwnedFd, OwnedFd) {
    let (mut master, mut slave) = (0, 0);
    let ws = libc::winsize {
        ws_row: ROWS,
        ws_col: COLS,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    // SAFETY: openpty writes two descriptors we then own.
    let rc = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            &ws,
        )
    };
    assert_eq!(rc, 0, "openpty failed");
    unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) }
}

struct Screen {
    parser: vt100::Parser,
    rx: mpsc::Receiver<Vec<u8>>,
    raw: Vec<u8>,
}

impl Screen {
    fn pump(&mut self, wait: Duration) {
        if let Ok(bytes) = self.rx.recv_timeout(wait) {
            self.parser.process(&bytes);
            self.raw.extend_from_slice(&bytes);
        }
        while let Ok(bytes) = self.rx.try_recv() {
            self.parser.process(&bytes);
            self.raw.extend_from_slice(&bytes);
        }
    }
    fn text(&self) -> String {
        self.parser.screen().contents()
    }
    fn wait_for(&mut self, what: &str, timeout: Duration) {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            self.pump(Duration::from_millis(50));
            if self.text().contains(what) {
                return;
            }
        }
        panic!(
            "{what:?} did not appear on the screen within {timeout:?}; screen:\n{}",
            self.text()
        );
    }
}

#[test]
fn tui_steers_the_solver_and_leaves_a_complete_recording() {
    let dir = std::env::temp_dir().join(format!("sphview-e2e-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("e2e.rrd");
    let (master, slave) = openpty();
    let stdio = || Stdio::from(slave.try_clone().unwrap());
    let mut child = {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_sphview"));
        cmd.args([
            "--case",
            "cases/air-air.toml",
            "--set",
            "time.t_end=5.0",
            "--save",
        ])
        .arg(&rrd)
        .env("TERM", "xterm-256color")
        .stdin(stdio())
        .stdout(stdio())
        .stderr(stdio());
        use std::os::unix::process::CommandExt;
        // SAFETY: only async-signal-safe calls between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                libc::setsid();
                libc::ioctl(0, libc::TIOCSCTTY as _, 0);
                Ok(())
            });
        }
        cmd.spawn().expect("starts")
    };
    let (tx, rx) = mpsc::channel();
    let mut reader = std::fs::File::from(master.try_clone().unwrap());
    std::thread::spawn(move || {
        let mut buf = [0u8; 65536];
        while let Ok(n) = reader.read(&mut buf) {
            if n == 0 || tx.send(buf[..n].to_vec()).is_err() {
                break;
            }
        }
    });
    let mut keys = std::fs::File::from(master.try_clone().unwrap());
    let mut screen = Screen {
        parser: vt100::Parser::new(
            std::num::NonZeroU16::new(ROWS).unwrap(),
            std::num::NonZeroU16::new(COLS).unwrap(),
            0,
        ),
        rx,
        raw: Vec::new(),
    };
    let mut press = |k: &str| {
        keys.write_all(k.as_bytes()).unwrap();
        keys.flush().unwrap();
        std::thread::sleep(Duration::from_millis(80));
    };

    screen.wait_for("alpha_rho", Duration::from_secs(30));
    screen.wait_for("steps/s", Duration::from_secs(10));
    // alpha_rho is the first row: right arrow raises it by 0.1; the solver thread logs the
    // change at the step it takes effect.
    press("\x1b[C");
    screen.wait_for("alpha_rho 0.5 -> 0.6", Duration::from_secs(10));
    // The resolution row: double it, which restarts the run with 800 particles per unit.
    for _ in 0..8 {
        press("\x1b[B");
    }
    press("\x1b[C");
    screen.wait_for("800 per unit length", Duration::from_secs(20));
    press("q");
    let end = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < end,
            "sphview did not quit; screen:\n{}",
            screen.text()
        );
        screen.pump(Duration::from_millis(50));
    };
    screen.pump(Duration::from_millis(200));
    assert!(
        status.success(),
        "exit {status:?}; screen:\n{}",
        screen.text()
    );

    // The terminal is restored: the alternate screen was left after it was entered, and the
    // line discipline is back to canonical mode with echo.
    let raw = String::from_utf8_lossy(&screen.raw);
    let entered = raw
        .rfind("\x1b[?1049h")
        .expect("entered the alternate screen");
    let left = raw.rfind("\x1b[?1049l").expect("left the alternate screen");
    assert!(left > entered);
    let mut tio: libc::termios = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { libc::tcgetattr(slave.as_raw_fd(), &mut tio) }, 0);
    assert!(
        tio.c_lflag & libc::ICANON != 0 && tio.c_lflag & libc::ECHO != 0,
        "raw mode left on"
    );
    assert!(
        raw.contains("recording: "),
        "no word of the recording: {raw}"
    );

    // Each run is its own complete recording.
    for f in [rrd.clone(), dir.join("e2e-run2.rrd")] {
        let c = sphview::recording::inspect(&f).unwrap_or_else(|e| panic!("{e}"));
        assert!(c.has_footer, "{} has no footer", f.display());
        assert_eq!(c.recordings, 1);
        assert_eq!(c.blueprints, 1);
        assert!(
            c.steps("/fields/rho/plot/sph") >= 1,
            "{}: no frames",
            f.display()
        );
    }
    let first = sphview::recording::inspect(&rrd).unwrap();
    assert!(
        first
            .log_lines
            .iter()
            .any(|l| l.contains("alpha_rho 0.5 -> 0.6")),
        "{:?}",
        first.log_lines
    );
    let _ = std::fs::remove_dir_all(&dir);
}
