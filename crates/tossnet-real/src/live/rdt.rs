//! ATI Net F/T's Raw Data Transfer over UDP (port 49152): the client `tossnet live` uses,
//! and a box that replays records (the loopback tests' peer).
//!
//! The client sends an 8-byte request — `uint16` header 0x1234, `uint16` command (2: start
//! high-speed streaming, 0: stop), `uint32` sample count (0: until stopped) — and receives
//! 36-byte records: `uint32` RDT sequence, `uint32` F/T sequence, `uint32` status, then
//! `int32` Fx, Fy, Fz, Tx, Ty, Tz in counts; all big-endian.

use super::rtde::resolve_addr;
use crate::error::RealError;
use crate::formats::netft::RdtRecord;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

const HEADER: u16 = 0x1234;
const START_STREAMING: u16 = 2;
const STOP_STREAMING: u16 = 0;
/// A record's size.
pub const RECORD_BYTES: usize = 36;

fn request(command: u16) -> [u8; 8] {
    let mut r = [0u8; 8];
    r[..2].copy_from_slice(&HEADER.to_be_bytes());
    r[2..4].copy_from_slice(&command.to_be_bytes());
    r
}

/// A record as the box sends it.
pub fn encode(r: &RdtRecord) -> [u8; RECORD_BYTES] {
    let mut b = [0u8; RECORD_BYTES];
    b[..4].copy_from_slice(&(r.rdt_sequence as u32).to_be_bytes());
    b[4..8].copy_from_slice(&(r.ft_sequence as u32).to_be_bytes());
    b[8..12].copy_from_slice(&r.status.to_be_bytes());
    for k in 0..6 {
        b[12 + 4 * k..16 + 4 * k].copy_from_slice(&(r.counts[k] as i32).to_be_bytes());
    }
    b
}

fn decode(b: &[u8; RECORD_BYTES]) -> RdtRecord {
    let u = |k: usize| u32::from_be_bytes(b[k..k + 4].try_into().expect("4 bytes"));
    RdtRecord {
        line: 0,
        rdt_sequence: u(0) as u64,
        ft_sequence: u(4) as u64,
        status: u(8),
        counts: std::array::from_fn(|k| u(12 + 4 * k) as i32 as i64),
        t_s: 0.0,
    }
}

/// A streaming RDT session.
pub struct RdtClient {
    sock: UdpSocket,
    peer: String,
    timeout: Duration,
}

impl RdtClient {
    /// Ask the box at `addr` (host or host:port; port 49152 by default) to stream; every wait
    /// is bounded by `timeout`.
    pub fn connect(addr: &str, timeout: Duration) -> Result<Self, RealError> {
        let sa = resolve_addr(addr, 49152)?;
        let peer = format!("F/T {sa}");
        let err = |e: std::io::Error| RealError::Peer(format!("{peer}: {e}"));
        let local = if sa.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" };
        let sock = UdpSocket::bind(local).map_err(err)?;
        sock.connect(sa).map_err(err)?;
        sock.set_read_timeout(Some(timeout)).map_err(err)?;
        sock.send(&request(START_STREAMING)).map_err(err)?;
        Ok(Self {
            sock,
            peer,
            timeout,
        })
    }

    /// The next record (its `t_s` is left 0: the caller stamps it).
    pub fn next_record(&mut self) -> Result<RdtRecord, RealError> {
        let mut b = [0u8; 64];
        loop {
            let n = self.sock.recv(&mut b).map_err(|e| {
                RealError::Peer(match e.kind() {
                    ErrorKind::WouldBlock | ErrorKind::TimedOut => format!(
                        "{}: no RDT record for {:.1} s (is the box streaming to this computer?)",
                        self.peer,
                        self.timeout.as_secs_f64()
                    ),
                    ErrorKind::ConnectionRefused => {
                        format!("{}: nothing listens there (connection refused)", self.peer)
                    }
                    _ => format!("{}: {e}", self.peer),
                })
            })?;
            // Anything but a record (another program's datagram) is not ours.
            if n == RECORD_BYTES {
                return Ok(decode(b[..RECORD_BYTES].try_into().expect("36 bytes")));
            }
        }
    }
}

impl Drop for RdtClient {
    fn drop(&mut self) {
        let _ = self.sock.send(&request(STOP_STREAMING));
    }
}

/// How the replaying box behaves.
#[derive(Clone, Debug, Default)]
pub struct RdtPeerOptions {
    /// Records (by index) never sent: lost UDP packets.
    pub drop: Vec<usize>,
    /// Records (by index) sent after their successor: late packets.
    pub late: Vec<usize>,
    /// Stop sending after this many records (the box falls silent).
    pub silent_after: Option<usize>,
}

/// A Net F/T box on 127.0.0.1 that answers the first start request by replaying `records`.
pub struct RdtPeer {
    /// Its address.
    pub addr: SocketAddr,
    thread: Option<std::thread::JoinHandle<Result<(), String>>>,
}

impl RdtPeer {
    /// Bind an ephemeral port of 127.0.0.1 and serve.
    pub fn spawn(records: Vec<RdtRecord>, o: RdtPeerOptions) -> std::io::Result<Self> {
        let sock = UdpSocket::bind("127.0.0.1:0")?;
        let addr = sock.local_addr()?;
        sock.set_read_timeout(Some(Duration::from_secs(10)))?;
        let thread = std::thread::spawn(move || -> Result<(), String> {
            let mut b = [0u8; 16];
            let (n, from) = sock.recv_from(&mut b).map_err(|e| e.to_string())?;
            if n != 8 || b[..2] != HEADER.to_be_bytes() || b[2..4] != START_STREAMING.to_be_bytes()
            {
                return Err(format!("not an RDT start request: {:?}", &b[..n]));
            }
            let mut order: Vec<usize> =
                (0..records.len()).filter(|i| !o.drop.contains(i)).collect();
            for &l in &o.late {
                if let Some(p) = order.iter().position(|&i| i == l) {
                    if p + 1 < order.len() {
                        order.swap(p, p + 1);
                    }
                }
            }
            for (k, &i) in order.iter().enumerate() {
                if o.silent_after == Some(k) {
                    break;
                }
                sock.send_to(&encode(&records[i]), from)
                    .map_err(|e| e.to_string())?;
                // At most 8 kHz (a real box sends at 1–7 kHz): loopback UDP drops what the
                // receiver's buffer cannot take.
                if k % 8 == 7 {
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
            Ok(())
        });
        Ok(Self {
            addr,
            thread: Some(thread),
        })
    }

    /// Wait for the peer to finish; its error, if it had one.
    pub fn join(mut self) -> Result<(), String> {
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| "peer panicked".to_string())?,
            None => Ok(()),
        }
    }
}
