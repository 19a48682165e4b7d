//! Universal Robots' Real-Time Data Exchange, protocol version 2, over TCP (port 30004): the
//! client `tossnet live` uses, and a protocol-exact controller that replays robot states (the
//! loopback tests' peer).
//!
//! Every package is `uint16 size` (header included), `uint8 type`, payload, big-endian. The
//! client requests protocol version 2 (`V`, payload `uint16` 2; reply `uint8` accepted), sets
//! up its output recipe (`O`, payload `double` frequency then the comma-separated variable
//! names; reply `uint8` recipe id then the comma-separated types, `NOT_FOUND` for an unknown
//! name), starts (`S`; reply `uint8` accepted) and then receives data packages (`U`: `uint8`
//! recipe id, then the variables in recipe order: `DOUBLE` 8 bytes, `VECTOR6D` 48, `UINT64`
//! 8). Text messages (`M`) from the controller are skipped.

use crate::error::RealError;
use crate::formats::rtde::RobotState;
use nalgebra::{UnitQuaternion, Vector3};
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::time::Duration;

const REQUEST_PROTOCOL_VERSION: u8 = b'V';
const GET_URCONTROL_VERSION: u8 = b'v';
const TEXT_MESSAGE: u8 = b'M';
const DATA_PACKAGE: u8 = b'U';
const SETUP_OUTPUTS: u8 = b'O';
const START: u8 = b'S';
const PAUSE: u8 = b'P';

/// The variables of the client's output recipe, in order.
pub const RECIPE: [&str; 4] = [
    "timestamp",
    "actual_TCP_pose",
    "actual_TCP_speed",
    "actual_digital_output_bits",
];
const TYPES: [&str; 4] = ["DOUBLE", "VECTOR6D", "VECTOR6D", "UINT64"];

fn package(kind: u8, payload: &[u8]) -> Vec<u8> {
    let mut p = Vec::with_capacity(3 + payload.len());
    p.extend_from_slice(&((3 + payload.len()) as u16).to_be_bytes());
    p.push(kind);
    p.extend_from_slice(payload);
    p
}

fn read_package(s: &mut TcpStream) -> std::io::Result<(u8, Vec<u8>)> {
    let mut h = [0u8; 3];
    s.read_exact(&mut h)?;
    let size = u16::from_be_bytes([h[0], h[1]]) as usize;
    if size < 3 {
        return Err(std::io::Error::new(
            ErrorKind::InvalidData,
            format!("package size {size} < 3"),
        ));
    }
    let mut payload = vec![0u8; size - 3];
    s.read_exact(&mut payload)?;
    Ok((h[2], payload))
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_be_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// The payload of a data package holding `state` (recipe id `id`).
fn encode_state(id: u8, s: &RobotState) -> Vec<u8> {
    let mut p = vec![id];
    p.extend_from_slice(&s.t_s.to_be_bytes());
    let r = s.orientation.scaled_axis();
    for x in s.position_m.iter().chain(r.iter()).chain(s.twist.iter()) {
        p.extend_from_slice(&x.to_be_bytes());
    }
    p.extend_from_slice(&s.digital_outputs.unwrap_or(0).to_be_bytes());
    p
}

fn decode_state(p: &[u8]) -> Option<RobotState> {
    if p.len() != 1 + 8 + 48 + 48 + 8 {
        return None;
    }
    let v: Vec<f64> = (0..13).map(|k| f64_at(p, 1 + 8 * k)).collect();
    let bits = u64::from_be_bytes(p[105..113].try_into().ok()?);
    Some(RobotState {
        t_s: v[0],
        position_m: Vector3::new(v[1], v[2], v[3]),
        orientation: UnitQuaternion::from_scaled_axis(Vector3::new(v[4], v[5], v[6])),
        twist: [v[7], v[8], v[9], v[10], v[11], v[12]],
        digital_outputs: Some(bits),
    })
}

/// An RTDE session streaming [`RECIPE`].
pub struct RtdeClient {
    stream: TcpStream,
    peer: String,
    recipe: u8,
    timeout: Duration,
}

/// `addr` (host or host:port) as a socket address, `default_port` when it has none.
pub(crate) fn resolve_addr(addr: &str, default_port: u16) -> Result<SocketAddr, RealError> {
    let with_port = if addr
        .rsplit_once(':')
        .is_some_and(|(_, p)| p.parse::<u16>().is_ok())
    {
        addr.to_string()
    } else {
        format!("{addr}:{default_port}")
    };
    with_port
        .to_socket_addrs()
        .map_err(|e| RealError::Peer(format!("{addr}: cannot resolve ({e})")))?
        .next()
        .ok_or_else(|| RealError::Peer(format!("{addr}: no address")))
}

impl RtdeClient {
    /// Connect to the controller at `addr` (host or host:port; port 30004 by default), set up
    /// the recipe at `frequency_hz` and start; every wait is bounded by `timeout`.
    pub fn connect(addr: &str, frequency_hz: f64, timeout: Duration) -> Result<Self, RealError> {
        let sa = resolve_addr(addr, 30004)?;
        let peer = format!("robot {sa}");
        let err = |what: &str, e: std::io::Error| RealError::Peer(format!("{peer}: {what}: {e}"));
        let stream = TcpStream::connect_timeout(&sa, timeout).map_err(|e| err("connect", e))?;
        stream
            .set_read_timeout(Some(timeout))
            .map_err(|e| err("socket", e))?;
        stream
            .set_write_timeout(Some(timeout))
            .map_err(|e| err("socket", e))?;
        let _ = stream.set_nodelay(true);
        let mut c = Self {
            stream,
            peer,
            recipe: 0,
            timeout,
        };
        let reply = c.request(REQUEST_PROTOCOL_VERSION, &2u16.to_be_bytes())?;
        if reply.first() != Some(&1) {
            return Err(c.fail("the controller refused RTDE protocol version 2"));
        }
        let mut setup = frequency_hz.to_be_bytes().to_vec();
        setup.extend_from_slice(RECIPE.join(",").as_bytes());
        let reply = c.request(SETUP_OUTPUTS, &setup)?;
        let types = String::from_utf8_lossy(reply.get(1..).unwrap_or_default()).to_string();
        let got: Vec<&str> = types.split(',').collect();
        if reply.is_empty() || got != TYPES {
            return Err(c.fail(&format!(
                "output recipe {} answered with types '{types}' (expected {})",
                RECIPE.join(","),
                TYPES.join(",")
            )));
        }
        c.recipe = reply[0];
        if c.request(START, &[])?.first() != Some(&1) {
            return Err(c.fail("the controller refused to start the output"));
        }
        Ok(c)
    }

    fn fail(&self, msg: &str) -> RealError {
        RealError::Peer(format!("{}: {msg}", self.peer))
    }

    fn io(&self, e: std::io::Error) -> RealError {
        match e.kind() {
            ErrorKind::WouldBlock | ErrorKind::TimedOut => self.fail(&format!(
                "no package for {:.1} s",
                self.timeout.as_secs_f64()
            )),
            ErrorKind::UnexpectedEof | ErrorKind::ConnectionReset => {
                self.fail("connection closed by the controller")
            }
            _ => self.fail(&e.to_string()),
        }
    }

    /// Send a control package and wait for its reply (text messages skipped).
    fn request(&mut self, kind: u8, payload: &[u8]) -> Result<Vec<u8>, RealError> {
        self.stream
            .write_all(&package(kind, payload))
            .map_err(|e| self.io(e))?;
        loop {
            let (k, p) = read_package(&mut self.stream).map_err(|e| self.io(e))?;
            match k {
                TEXT_MESSAGE => continue,
                k if k == kind => return Ok(p),
                other => {
                    return Err(self.fail(&format!(
                        "answered package '{}' to '{}'",
                        other as char, kind as char
                    )))
                }
            }
        }
    }

    /// The next robot state.
    pub fn next_state(&mut self) -> Result<RobotState, RealError> {
        loop {
            let (k, p) = read_package(&mut self.stream).map_err(|e| self.io(e))?;
            match k {
                DATA_PACKAGE if p.first() == Some(&self.recipe) => {
                    return decode_state(&p).ok_or_else(|| {
                        self.fail(&format!(
                            "data package of {} bytes, the recipe has 113",
                            p.len()
                        ))
                    })
                }
                TEXT_MESSAGE | DATA_PACKAGE => continue,
                other => return Err(self.fail(&format!("unexpected package '{}'", other as char))),
            }
        }
    }
}

/// How the replaying controller behaves.
#[derive(Clone, Debug, Default)]
pub struct RtdePeerOptions {
    /// Close the connection after sending this many states.
    pub close_after: Option<usize>,
    /// Wait between states (0: as fast as the socket takes them).
    pub period: Duration,
}

/// A controller on 127.0.0.1 that serves one RTDE client and replays `states`.
pub struct RtdePeer {
    /// Its address.
    pub addr: SocketAddr,
    thread: Option<std::thread::JoinHandle<Result<(), String>>>,
}

impl RtdePeer {
    /// Listen on an ephemeral port of 127.0.0.1 and serve the first client.
    pub fn spawn(states: Vec<RobotState>, o: RtdePeerOptions) -> std::io::Result<Self> {
        let l = TcpListener::bind("127.0.0.1:0")?;
        let addr = l.local_addr()?;
        let thread = std::thread::spawn(move || -> Result<(), String> {
            let (mut s, _) = l.accept().map_err(|e| e.to_string())?;
            s.set_read_timeout(Some(Duration::from_secs(10)))
                .map_err(|e| e.to_string())?;
            let mut recipe_ok = false;
            loop {
                let (k, p) = read_package(&mut s).map_err(|e| e.to_string())?;
                let reply = match k {
                    REQUEST_PROTOCOL_VERSION => {
                        let v = p.get(..2).map(|b| u16::from_be_bytes([b[0], b[1]]));
                        vec![(v == Some(2)) as u8]
                    }
                    GET_URCONTROL_VERSION => [5u32, 15, 0, 0]
                        .iter()
                        .flat_map(|x| x.to_be_bytes())
                        .collect(),
                    SETUP_OUTPUTS => {
                        let names =
                            String::from_utf8_lossy(p.get(8..).unwrap_or_default()).to_string();
                        let types: Vec<&str> = names
                            .split(',')
                            .map(|n| match RECIPE.iter().position(|r| *r == n) {
                                Some(i) => TYPES[i],
                                None => "NOT_FOUND",
                            })
                            .collect();
                        recipe_ok = types == TYPES;
                        let mut r = vec![1u8];
                        r.extend_from_slice(types.join(",").as_bytes());
                        r
                    }
                    START => vec![recipe_ok as u8],
                    PAUSE => vec![1],
                    other => return Err(format!("unexpected package '{}'", other as char)),
                };
                s.write_all(&package(k, &reply))
                    .map_err(|e| e.to_string())?;
                if k == START && recipe_ok {
                    break;
                }
            }
            for (i, st) in states.iter().enumerate() {
                if o.close_after == Some(i) {
                    return Ok(());
                }
                if s.write_all(&package(DATA_PACKAGE, &encode_state(1, st)))
                    .is_err()
                {
                    return Ok(()); // the client hung up
                }
                if !o.period.is_zero() {
                    std::thread::sleep(o.period);
                }
            }
            // Keep the connection open until the client leaves.
            let mut b = [0u8; 1];
            let _ = s.read(&mut b);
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
