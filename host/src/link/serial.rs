//! [`SerialLink`]: a board on a serial port (8N1, no flow control, raw
//! mode), through the `serialport` crate.
//!
//! Reading waits up to the timeout for the first byte and returns what has
//! arrived; a read timeout is "nothing yet", any other error a broken link.
//! [`Link::reconnect`] re-opens the device, trying for a few seconds (a
//! USB serial device re-appears under the same path after a replug).

use std::io::{self, Read, Write};
use std::time::Duration;

use serialport::{ClearBuffer, SerialPort};

use super::Link;

/// How long [`SerialLink::reconnect`] keeps trying.
const REOPEN_TRIES: usize = 25;
const REOPEN_PAUSE: Duration = Duration::from_millis(200);

/// A serial port to a board.
pub struct SerialLink {
    path: String,
    baud: u32,
    port: Option<Box<dyn SerialPort>>,
}

fn open_port(path: &str, baud: u32) -> io::Result<Box<dyn SerialPort>> {
    let port = serialport::new(path, baud)
        .timeout(Duration::from_millis(10))
        .open()
        .map_err(io::Error::from)?;
    // Whatever the device buffered before belongs to nobody.
    port.clear(ClearBuffer::All).map_err(io::Error::from)?;
    Ok(port)
}

impl SerialLink {
    /// Opens `path` at `baud`.
    pub fn open(path: &str, baud: u32) -> io::Result<Self> {
        Ok(Self {
            path: path.to_string(),
            baud,
            port: Some(open_port(path, baud)?),
        })
    }

    fn port(&mut self) -> io::Result<&mut Box<dyn SerialPort>> {
        self.port
            .as_mut()
            .ok_or_else(|| io::Error::new(io::ErrorKind::NotConnected, "serial port closed"))
    }
}

impl Link for SerialLink {
    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        let port = self.port()?;
        port.write_all(frame)?;
        port.flush()
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let port = self.port()?;
        port.set_timeout(timeout.max(Duration::from_millis(1)))
            .map_err(io::Error::from)?;
        match port.read(buf) {
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }

    fn reconnect(&mut self) -> io::Result<()> {
        self.port = None;
        let mut last = None;
        for _ in 0..REOPEN_TRIES {
            match open_port(&self.path, self.baud) {
                Ok(p) => {
                    self.port = Some(p);
                    return Ok(());
                }
                Err(e) => last = Some(e),
            }
            std::thread::sleep(REOPEN_PAUSE);
        }
        Err(last.unwrap_or_else(|| io::Error::other("could not re-open the serial port")))
    }

    fn describe(&self) -> String {
        format!("serial port {} at {} baud", self.path, self.baud)
    }
}
