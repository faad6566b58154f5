//! [`TcpLink`]: a board behind a TCP stream, such as an emulated
//! microcontroller whose serial port is forwarded to a local port
//! (`--plant tcp:127.0.0.1:PORT`).

use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use super::Link;

/// A TCP connection to a board.
pub struct TcpLink {
    addr: String,
    stream: Option<TcpStream>,
}

fn connect(addr: &str) -> io::Result<TcpStream> {
    let stream = TcpStream::connect(addr)?;
    stream.set_nodelay(true)?;
    Ok(stream)
}

impl TcpLink {
    /// Connects to `addr` (`HOST:PORT`).
    pub fn connect(addr: &str) -> io::Result<Self> {
        Ok(Self {
            addr: addr.to_string(),
            stream: Some(connect(addr)?),
        })
    }

    fn stream(&mut self) -> io::Result<&mut TcpStream> {
        self.stream
            .as_mut()
            .ok_or_else(|| io::Error::new(io::ErrorKind::NotConnected, "not connected"))
    }
}

impl Link for TcpLink {
    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        self.stream()?.write_all(frame)
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let stream = self.stream()?;
        stream.set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        match stream.read(buf) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::ConnectionAborted,
                "the board closed the connection",
            )),
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }

    fn reconnect(&mut self) -> io::Result<()> {
        self.stream = None;
        self.stream = Some(connect(&self.addr)?);
        Ok(())
    }

    fn describe(&self) -> String {
        format!("TCP {}", self.addr)
    }
}
