//! touchdown's own MAVLink transports for the two links whose behaviour the `mavlink` crate's
//! do not give: `udpin`, whose peer is pinned, and `serial`, opened with a timeout. TCP and
//! `udpout` use the crate's.
//!
//! - [`PinnedUdp`] (`udpin:HOST:PORT`): the crate's server socket sends to whichever address
//!   sent the last datagram, so any datagram on the port redirects where the targets go. Here
//!   the peer is pinned to the first address that sends an autopilot's HEARTBEAT (of
//!   `target_system` when one is given); datagrams from other addresses are ignored and
//!   counted, and until a peer is pinned a send goes nowhere and fails ("no peer yet"), so it
//!   is never counted as sent.
//! - [`SerialLink`] (`serial:DEVICE:BAUD`): mavlink-core 0.16 opens the port with a zero read
//!   timeout, so its receive loop spins a core, and a full tty buffer fails its sends (which
//!   reopened the port in a loop). Here the port is opened with [`SERIAL_TIMEOUT`] for reads and
//!   writes, reads and writes go through two handles of the port (a waiting read never delays
//!   a write), and a write that times out is a dropped message (`TimedOut`), not a lost link.

use std::collections::VecDeque;
use std::io::{self, Write};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use mavlink::development::{MavAutopilot, MavMessage};
use mavlink::error::{MessageReadError, MessageWriteError};
use mavlink::peek_reader::PeekReader;
use mavlink::{MavConnection, MavHeader};

/// Whether `msg` from `header` is the HEARTBEAT of an autopilot (of `target_system` when given).
pub fn is_autopilot_heartbeat(header: &MavHeader, msg: &MavMessage, target: Option<u8>) -> bool {
    matches!(msg, MavMessage::HEARTBEAT(h) if h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID)
        && target.is_none_or(|t| t == header.system_id)
}

/// The methods of a MAVLink 2 connection that reads parsed messages only: raw reads are not
/// offered, `try_recv` is `recv` (whose reads time out), and the protocol stays version 2.
macro_rules! mavlink2_only {
    () => {
        fn recv_raw(&self) -> Result<mavlink::MAVLinkMessageRaw, mavlink::error::MessageReadError> {
            Err(mavlink::error::MessageReadError::Io(
                std::io::ErrorKind::WouldBlock.into(),
            ))
        }

        fn try_recv(
            &self,
        ) -> Result<
            (mavlink::MavHeader, mavlink::development::MavMessage),
            mavlink::error::MessageReadError,
        > {
            self.recv()
        }

        fn set_protocol_version(&mut self, _: mavlink::MavlinkVersion) {}

        fn protocol_version(&self) -> mavlink::MavlinkVersion {
            mavlink::MavlinkVersion::V2
        }

        fn set_allow_recv_any_version(&mut self, _: bool) {}

        fn allow_recv_any_version(&self) -> bool {
            false
        }
    };
}
#[cfg(test)]
pub(crate) use mavlink2_only;

fn would_block() -> MessageReadError {
    MessageReadError::Io(io::ErrorKind::WouldBlock.into())
}

/// Read timeout of the UDP socket: the receive thread checks for a stop this often.
const UDP_READ_TIMEOUT: Duration = Duration::from_millis(200);

/// A `udpin` socket whose peer is pinned to the autopilot (see the module doc).
pub struct PinnedUdp {
    socket: UdpSocket,
    target_system: Option<u8>,
    peer: Mutex<Option<SocketAddr>>,
    /// Messages of the last datagram not returned yet (a datagram may hold several).
    pending: Mutex<VecDeque<(MavHeader, MavMessage)>>,
    /// Datagrams from an address other than the pinned peer's (or, before one is pinned,
    /// holding no autopilot heartbeat), ignored.
    foreign: Arc<AtomicU64>,
}

impl PinnedUdp {
    /// Binds `addr` (HOST:PORT); ignored datagrams are counted into `foreign`.
    pub fn bind(
        addr: &str,
        target_system: Option<u8>,
        foreign: Arc<AtomicU64>,
    ) -> io::Result<Self> {
        let socket = UdpSocket::bind(addr)?;
        socket.set_read_timeout(Some(UDP_READ_TIMEOUT))?;
        Ok(Self {
            socket,
            target_system,
            peer: Mutex::new(None),
            pending: Mutex::new(VecDeque::new()),
            foreign,
        })
    }

    /// The pinned peer, if any.
    pub fn peer(&self) -> Option<SocketAddr> {
        *self.peer.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Reads one datagram and queues its messages: from the pinned peer, or, before one is
    /// pinned, the autopilot heartbeat that pins its sender.
    fn read_datagram(&self) -> Result<(), MessageReadError> {
        let mut buf = [0u8; 2048];
        let (n, from) = self.socket.recv_from(&mut buf)?;
        let mut peer = self.peer.lock().unwrap_or_else(|e| e.into_inner());
        match admit_datagram(&mut peer, from, &buf[..n], self.target_system) {
            Some(messages) => self
                .pending
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .extend(messages),
            None => {
                self.foreign.fetch_add(1, Ordering::Relaxed);
            }
        }
        Ok(())
    }
}

/// The MAVLink 2 messages of one datagram from `from`, or `None` when it is to be ignored:
/// from an address other than the pinned `peer`, or, before a peer is pinned, holding no
/// autopilot heartbeat (of `target_system` when given), whose sender it pins. Bytes that do
/// not parse are skipped by the MAVLink reader. A pure function of its input (the `udpin`
/// receive path, fuzzed as such).
pub fn admit_datagram<A: PartialEq + Copy>(
    peer: &mut Option<A>,
    from: A,
    bytes: &[u8],
    target_system: Option<u8>,
) -> Option<Vec<(MavHeader, MavMessage)>> {
    let mut reader = PeekReader::new(bytes);
    let mut messages = Vec::new();
    while let Ok(m) = mavlink::read_v2_msg::<MavMessage, _>(&mut reader) {
        messages.push(m);
    }
    match *peer {
        Some(p) if p != from => None,
        Some(_) => Some(messages),
        None => {
            let pins = messages
                .iter()
                .any(|(h, m)| is_autopilot_heartbeat(h, m, target_system));
            pins.then(|| {
                *peer = Some(from);
                messages
            })
        }
    }
}

impl MavConnection<MavMessage> for PinnedUdp {
    fn recv(&self) -> Result<(MavHeader, MavMessage), MessageReadError> {
        if let Some(m) = self
            .pending
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .pop_front()
        {
            return Ok(m);
        }
        self.read_datagram()?;
        self.pending
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .pop_front()
            .ok_or_else(would_block)
    }

    fn send(&self, header: &MavHeader, data: &MavMessage) -> Result<usize, MessageWriteError> {
        let Some(peer) = self.peer() else {
            return Err(MessageWriteError::Io(io::Error::new(
                io::ErrorKind::NotConnected,
                "no peer yet: no autopilot HEARTBEAT has arrived on the udpin port",
            )));
        };
        let mut bytes = Vec::with_capacity(300);
        mavlink::write_v2_msg(&mut bytes, *header, data)?;
        Ok(self.socket.send_to(&bytes, peer)?)
    }

    mavlink2_only!();
}

/// Read and write timeout of a serial port.
pub const SERIAL_TIMEOUT: Duration = Duration::from_millis(100);

/// A serial port opened with a timeout (see the module doc).
pub struct SerialLink {
    reader: Mutex<PeekReader<Box<dyn serialport::SerialPort>>>,
    writer: Mutex<Box<dyn serialport::SerialPort>>,
}

impl SerialLink {
    /// Opens `port` at `baud` (8N1, no flow control).
    pub fn open(port: &str, baud: u32) -> io::Result<Self> {
        let read = serialport::new(port, baud)
            .timeout(SERIAL_TIMEOUT)
            .open()
            .map_err(io::Error::from)?;
        let write = read.try_clone().map_err(io::Error::from)?;
        Ok(Self {
            reader: Mutex::new(PeekReader::new(read)),
            writer: Mutex::new(write),
        })
    }
}

impl MavConnection<MavMessage> for SerialLink {
    fn recv(&self) -> Result<(MavHeader, MavMessage), MessageReadError> {
        let mut reader = self.reader.lock().unwrap_or_else(|e| e.into_inner());
        mavlink::read_v2_msg::<MavMessage, _>(&mut *reader)
    }

    fn send(&self, header: &MavHeader, data: &MavMessage) -> Result<usize, MessageWriteError> {
        let mut bytes = Vec::with_capacity(300);
        mavlink::write_v2_msg(&mut bytes, *header, data)?;
        let mut port = self.writer.lock().unwrap_or_else(|e| e.into_inner());
        port.write_all(&bytes)?;
        Ok(bytes.len())
    }

    mavlink2_only!();
}
