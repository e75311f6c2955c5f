//! The MAVLink 2 connection to the autopilot (the `mavlink` crate, `development` dialect).
//!
//! touchdown is a companion-computer component (`MAV_TYPE_ONBOARD_CONTROLLER`, component 191
//! by default) that sends HEARTBEAT at 1 Hz from its own thread, the target messages from a
//! sender thread fed by the vision loop, and reads ATTITUDE, LOCAL_POSITION_NED and TIMESYNC from a receive thread.
//! Everything read from the link is untrusted: a message that does not parse is skipped by the
//! MAVLink reader, non-finite values are ignored, and nothing the receive thread does can block
//! the vision loop (it only updates a small shared state under a mutex held for a copy).
//!
//! Stream links (TCP, serial) come back by themselves: when a read hits the end of the stream or
//! an I/O error, or a send fails, the link is marked down and the receive thread opens the
//! address again (every 0.5 s, backing off to 5 s) while the vision loop goes on and counts its
//! messages as not sent; heartbeats resume on the new connection. UDP has no connection to lose.
//!
//! Target messages go through a one-slot outbox to a sender thread ([`MavlinkLink::queue`]):
//! the vision loop never waits on a write (a TCP peer that stops reading blocks the sender, not
//! the loop), a message not yet written when a newer frame's arrives is replaced (counted), and
//! every message is checked against the monotonic clock just before it is written: one whose
//! frame was captured more than the link's `max_age` ago is dropped (counted as stale), so
//! nothing is sent late.
//!
//! Clocks: touchdown's clock is the time since the link was opened (`start`), and every
//! message is stamped in it. TIMESYNC requests from the autopilot (tc1 = 0) are answered with
//! that clock: PX4 learns the offset from them and converts the stamps of LANDING_TARGET and
//! VISION_POSITION_ESTIMATE into its own clock itself (`sync_stamp` in its receiver), so a
//! stamp already in PX4's clock would be shifted twice; ArduPilot stamps LANDING_TARGET on
//! arrival. The heartbeat reports `MAV_STATE_ACTIVE` while the camera delivers frames and
//! `MAV_STATE_CRITICAL` while it does not ([`MavlinkLink::set_camera_ok`]).

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mavlink::development::{
    LandingTargetType, MavAutopilot, MavFrame, MavMessage, MavModeFlag, MavState, MavType,
    TargetObsFrame, HEARTBEAT_DATA, LANDING_TARGET_DATA, TARGET_RELATIVE_DATA, TIMESYNC_DATA,
    VISION_POSITION_ESTIMATE_DATA,
};
use mavlink::{MavConnection, MavHeader, MavlinkVersion};
use nalgebra::Vector3;

use super::transport::{is_autopilot_heartbeat, PinnedUdp, SerialLink};
use super::{LandingTargetFields, VehicleState};
use crate::io::latest::LatestSlot;

/// Errors opening the link.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The address is not one of the supported forms.
    #[error("bad --mavlink address `{0}`: expected udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or serial:/dev/ttyX:BAUD")]
    BadAddress(String),
    /// The connection could not be opened.
    #[error("cannot open MAVLink link {address}: {source}")]
    Open {
        /// The address.
        address: String,
        /// What the system said.
        source: std::io::Error,
    },
}

/// Translates touchdown's address forms into the `mavlink` crate's.
pub fn parse_address(address: &str) -> Result<String, LinkError> {
    let bad = || LinkError::BadAddress(address.to_owned());
    let (scheme, rest) = address.split_once(':').ok_or_else(bad)?;
    let host_port_ok = |r: &str| {
        r.rsplit_once(':')
            .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok())
    };
    match scheme {
        "udpout" | "udpin" | "udpbcast" if host_port_ok(rest) => Ok(address.to_owned()),
        "tcp" | "tcpout" if host_port_ok(rest) => Ok(format!("tcpout:{rest}")),
        "tcpin" if host_port_ok(rest) => Ok(address.to_owned()),
        "serial" => {
            let (port, baud) = rest.rsplit_once(':').ok_or_else(bad)?;
            if port.is_empty() || baud.parse::<u32>().map_or(true, |b| b == 0) {
                return Err(bad());
            }
            Ok(address.to_owned())
        }
        _ => Err(bad()),
    }
}

/// What the receive thread has learnt from the autopilot: a pure function of the messages
/// received and their arrival times ([`ReceivedState::receive`]), so that what the link keeps
/// from untrusted bytes can be tested and fuzzed without a socket.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReceivedState {
    /// The autopilot's system and component: those of the first autopilot HEARTBEAT (of
    /// `--target-system` when given). Vehicle state comes from it alone.
    autopilot: Option<(u8, u8)>,
    /// With the autopilot's own time stamp (time_boot_ms) and the arrival.
    attitude: Option<((f64, f64, f64), u32, Instant)>,
    position: Option<(Vector3<f64>, u32, Instant)>,
}

/// What one received message did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Reception {
    /// Vehicle state ignored: from a system or component other than the autopilot's, or older
    /// than the last by the autopilot's own stamp.
    pub foreign: bool,
    /// The answer to send back (a TIMESYNC request's, stamped with touchdown's clock).
    pub reply: Option<MavMessage>,
}

impl ReceivedState {
    /// Takes one message from `header`'s sender, arrived at `now`; `clock_ns` is touchdown's
    /// clock then (what a TIMESYNC request is answered with), `target` the `--target-system`.
    /// Non-finite values are ignored.
    pub fn receive(
        &mut self,
        header: &MavHeader,
        msg: &MavMessage,
        now: Instant,
        clock_ns: i64,
        target: Option<u8>,
    ) -> Reception {
        let mut out = Reception::default();
        if self.autopilot.is_none() && is_autopilot_heartbeat(header, msg, target) {
            self.autopilot = Some((header.system_id, header.component_id));
        }
        let from_autopilot = self.autopilot == Some((header.system_id, header.component_id));
        match msg {
            MavMessage::ATTITUDE(a) => {
                let v = (a.roll as f64, a.pitch as f64, a.yaw as f64);
                if !from_autopilot || !newer(a.time_boot_ms, self.attitude.map(|x| x.1)) {
                    out.foreign = true;
                } else if [v.0, v.1, v.2].iter().all(|x| x.is_finite()) {
                    self.attitude = Some((v, a.time_boot_ms, now));
                }
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                let v = Vector3::new(p.x as f64, p.y as f64, p.z as f64);
                if !from_autopilot || !newer(p.time_boot_ms, self.position.map(|x| x.1)) {
                    out.foreign = true;
                } else if v.iter().all(|x| x.is_finite()) {
                    self.position = Some((v, p.time_boot_ms, now));
                }
            }
            // A request: answered with our clock, the one every message is stamped in.
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                out.reply = Some(MavMessage::TIMESYNC(TIMESYNC_DATA {
                    tc1: clock_ns,
                    ts1: t.ts1,
                    target_system: 0,
                    target_component: 0,
                }));
            }
            _ => {}
        }
        out
    }

    /// The autopilot's system and component ids, once its HEARTBEAT came.
    pub fn autopilot(&self) -> Option<(u8, u8)> {
        self.autopilot
    }

    /// The vehicle's latest position and attitude at `now`, when both are at most
    /// [`VEHICLE_STATE_MAX_AGE`] old.
    pub fn vehicle_state(&self, now: Instant) -> Option<VehicleState> {
        let (att, _, ta) = self.attitude?;
        let (pos, _, tp) = self.position?;
        let fresh = |t: Instant| now.saturating_duration_since(t) <= VEHICLE_STATE_MAX_AGE;
        (fresh(ta) && fresh(tp)).then_some(VehicleState {
            position_ned: pos,
            roll_pitch_yaw: att,
        })
    }

    /// The vehicle's latest ATTITUDE (roll, pitch, yaw) at `now`, when fresh.
    pub fn attitude(&self, now: Instant) -> Option<(f64, f64, f64)> {
        let (att, _, t) = self.attitude?;
        (now.saturating_duration_since(t) <= VEHICLE_STATE_MAX_AGE).then_some(att)
    }
}

/// Whether a state message stamped `boot_ms` by the autopilot is newer than the one kept
/// (stamped `last`): not older, or so much older that the autopilot has restarted.
fn newer(boot_ms: u32, last: Option<u32>) -> bool {
    last.is_none_or(|l| boot_ms >= l || l - boot_ms > 10_000)
}

/// Counters for the report.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct LinkStats {
    /// Target messages sent.
    pub targets_sent: u64,
    /// Sends that failed (link down): reported, retried on the next frame.
    pub send_errors: u64,
    /// Target messages not written because their frame was older than the link's `max_age`
    /// when their turn came.
    pub stale_dropped: u64,
    /// Frames' target messages replaced in the outbox by a newer frame's before they were
    /// written.
    pub replaced: u64,
    /// Messages received and parsed.
    pub received: u64,
    /// Heartbeats sent.
    pub heartbeats: u64,
    /// Times a dropped stream link (TCP, serial) was opened again.
    pub reconnects: u64,
    /// Vehicle state from a system or component other than the autopilot's, state older than
    /// the last by the autopilot's own stamp, and (udpin) datagrams from an address other than
    /// the pinned peer's: all ignored.
    pub foreign: u64,
    /// The autopilot's system and component ids, once its HEARTBEAT came.
    pub autopilot: Option<(u8, u8)>,
    /// The oldest a target message was when written (capture to write), milliseconds.
    pub max_send_age_ms: f64,
}

/// The state older than this is not used for PX4 messages.
pub const VEHICLE_STATE_MAX_AGE: Duration = Duration::from_millis(500);

type Connection = dyn MavConnection<MavMessage> + Send + Sync;

/// The current connection: `None` while a dropped stream link is being opened again.
#[derive(Clone)]
struct Slot(Arc<Mutex<Option<Arc<Connection>>>>);

impl Slot {
    fn new(conn: Arc<Connection>) -> Self {
        Self(Arc::new(Mutex::new(Some(conn))))
    }

    /// The connection, if up (a clone of the handle, so the lock is held only for the copy).
    fn get(&self) -> Option<Arc<Connection>> {
        self.0.lock().ok()?.clone()
    }

    fn set(&self, conn: Option<Arc<Connection>>) {
        if let Ok(mut slot) = self.0.lock() {
            *slot = conn;
        }
    }

    /// Marks `conn` down, unless it was replaced already.
    fn drop_if_current(&self, conn: &Arc<Connection>) {
        if let Ok(mut slot) = self.0.lock() {
            if slot.as_ref().is_some_and(|c| Arc::ptr_eq(c, conn)) {
                *slot = None;
            }
        }
    }
}

/// Opens `url` (the `mavlink` crate's form) as MAVLink 2: `udpin` and `serial` through
/// touchdown's own transports (a pinned peer, a port with a timeout; see
/// [`super::transport`]), the rest through the crate's.
fn connect(
    url: &str,
    target_system: Option<u8>,
    foreign: &Arc<AtomicU64>,
) -> std::io::Result<Arc<Connection>> {
    if let Some(addr) = url.strip_prefix("udpin:") {
        return Ok(Arc::new(PinnedUdp::bind(
            addr,
            target_system,
            foreign.clone(),
        )?));
    }
    if let Some(rest) = url.strip_prefix("serial:") {
        let bad = || std::io::Error::new(std::io::ErrorKind::InvalidInput, "bad serial address");
        let (port, baud) = rest.rsplit_once(':').ok_or_else(bad)?;
        let baud = baud.parse::<u32>().map_err(|_| bad())?;
        return Ok(Arc::new(SerialLink::open(port, baud)?));
    }
    let mut conn = mavlink::connect::<MavMessage>(url)?;
    conn.set_protocol_version(MavlinkVersion::V2);
    Ok(Arc::from(conn))
}

/// Whether a write error is a timeout (a full buffer: the message is dropped, the link stays).
fn write_timed_out(error: &mavlink::error::MessageWriteError) -> bool {
    use std::io::ErrorKind::{Interrupted, TimedOut, WouldBlock};
    matches!(error, mavlink::error::MessageWriteError::Io(e)
        if matches!(e.kind(), WouldBlock | TimedOut | Interrupted))
}

/// Whether a read error means the stream is gone (rather than no data yet).
fn stream_lost(error: &mavlink::error::MessageReadError) -> bool {
    use std::io::ErrorKind::{Interrupted, TimedOut, WouldBlock};
    match error {
        mavlink::error::MessageReadError::Io(e) => {
            !matches!(e.kind(), WouldBlock | TimedOut | Interrupted)
        }
        _ => false,
    }
}

/// First and longest wait between attempts to open a dropped stream link again.
const RECONNECT_FIRST: Duration = Duration::from_millis(500);
const RECONNECT_MAX: Duration = Duration::from_secs(5);
/// A connection that stayed up this long resets the back-off; one that drops sooner (a peer
/// that accepts, then closes at once) makes the next attempt wait longer.
const RECONNECT_STABLE: Duration = Duration::from_secs(5);

/// The target messages of one frame, waiting in the outbox.
struct Outgoing {
    /// When the frame was captured: the messages are dropped once older than `max_age`.
    capture: Instant,
    messages: [Option<MavMessage>; 3],
}

/// An open link with its heartbeat, receive and sender threads.
pub struct MavlinkLink {
    conn: Slot,
    /// TCP or serial: reopened when it drops.
    stream: bool,
    shared: Arc<Mutex<ReceivedState>>,
    sequence: Arc<AtomicU8>,
    system_id: u8,
    component_id: u8,
    start: Instant,
    stop: Arc<AtomicBool>,
    camera_ok: Arc<AtomicBool>,
    outbox: Arc<LatestSlot<Outgoing>>,
    /// Bundles taken by the sender and not finished yet (0 or 1).
    in_flight: Arc<AtomicU64>,
    stats_sent: Arc<AtomicU64>,
    stats_errors: Arc<AtomicU64>,
    stats_stale: Arc<AtomicU64>,
    stats_received: Arc<AtomicU64>,
    stats_heartbeats: Arc<AtomicU64>,
    stats_reconnects: Arc<AtomicU64>,
    stats_foreign: Arc<AtomicU64>,
    /// The oldest a written target message was, microseconds.
    stats_max_age_us: Arc<AtomicU64>,
    target_system: Option<u8>,
    threads: Vec<JoinHandle<()>>,
}

fn now_ns(start: Instant) -> i64 {
    start.elapsed().as_nanos().min(i64::MAX as u128) as i64
}

/// Sends `msg` on the current connection; false when the link is down or the send failed (a
/// failed send on a stream link marks it down, for the receive thread to reopen).
fn send(
    slot: &Slot,
    stream: bool,
    sequence: &AtomicU8,
    system_id: u8,
    component_id: u8,
    msg: &MavMessage,
) -> bool {
    let Some(conn) = slot.get() else {
        return false;
    };
    let header = MavHeader {
        system_id,
        component_id,
        sequence: sequence.fetch_add(1, Ordering::Relaxed),
    };
    match conn.send(&header, msg) {
        Ok(_) => true,
        Err(e) => {
            // A full buffer drops this message; any other error is a lost stream link.
            if stream && !write_timed_out(&e) {
                slot.drop_if_current(&conn);
            }
            false
        }
    }
}

/// The heartbeat's state: active while the camera delivers.
fn heartbeat(camera_ok: bool) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: if camera_ok {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_CRITICAL
        },
        mavlink_version: 3,
    })
}

impl MavlinkLink {
    /// Opens `address` (see [`parse_address`]) and starts the heartbeat, receive and sender
    /// threads. `start` is the instant touchdown's clock counts from; a target message whose
    /// frame was captured more than `max_age` before its turn to be written is dropped; vehicle
    /// state is taken from the first autopilot that sends a HEARTBEAT (of `target_system` when
    /// given).
    pub fn open(
        address: &str,
        system_id: u8,
        component_id: u8,
        start: Instant,
        max_age: Duration,
        target_system: Option<u8>,
    ) -> Result<Self, LinkError> {
        let url = parse_address(address)?;
        let foreign = Arc::new(AtomicU64::new(0));
        let conn = connect(&url, target_system, &foreign).map_err(|source| LinkError::Open {
            address: address.to_owned(),
            source,
        })?;
        let stream = !url.starts_with("udp");
        let mut link = Self::with_connection(conn, stream, system_id, component_id, start);
        link.stats_foreign = foreign;
        link.target_system = target_system;
        link.spawn_heartbeat();
        link.spawn_receiver(url);
        link.spawn_sender(max_age);
        Ok(link)
    }

    fn with_connection(
        conn: Arc<Connection>,
        stream: bool,
        system_id: u8,
        component_id: u8,
        start: Instant,
    ) -> Self {
        Self {
            conn: Slot::new(conn),
            stream,
            shared: Arc::new(Mutex::new(ReceivedState::default())),
            sequence: Arc::new(AtomicU8::new(0)),
            system_id,
            component_id,
            start,
            stop: Arc::new(AtomicBool::new(false)),
            camera_ok: Arc::new(AtomicBool::new(true)),
            outbox: Arc::new(LatestSlot::default()),
            in_flight: Arc::new(AtomicU64::new(0)),
            stats_sent: Arc::new(AtomicU64::new(0)),
            stats_errors: Arc::new(AtomicU64::new(0)),
            stats_stale: Arc::new(AtomicU64::new(0)),
            stats_received: Arc::new(AtomicU64::new(0)),
            stats_heartbeats: Arc::new(AtomicU64::new(0)),
            stats_reconnects: Arc::new(AtomicU64::new(0)),
            stats_foreign: Arc::new(AtomicU64::new(0)),
            stats_max_age_us: Arc::new(AtomicU64::new(0)),
            target_system: None,
            threads: Vec::new(),
        }
    }

    fn spawn_heartbeat(&mut self) {
        let (conn, seq, stop, camera_ok) = (
            self.conn.clone(),
            self.sequence.clone(),
            self.stop.clone(),
            self.camera_ok.clone(),
        );
        let (sys, comp) = (self.system_id, self.component_id);
        let beats = self.stats_heartbeats.clone();
        let stream = self.stream;
        self.threads.push(std::thread::spawn(move || {
            let mut next = Instant::now();
            while !stop.load(Ordering::Relaxed) {
                if Instant::now() >= next {
                    let beat = heartbeat(camera_ok.load(Ordering::Relaxed));
                    if send(&conn, stream, &seq, sys, comp, &beat) {
                        beats.fetch_add(1, Ordering::Relaxed);
                    }
                    next += Duration::from_secs(1);
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }));
    }

    /// The sender: takes the newest frame's messages from the outbox and writes them, each
    /// only while its frame is at most `max_age` old. Detached, like the receiver: a write
    /// blocked on a peer that stopped reading cannot be interrupted portably.
    fn spawn_sender(&mut self, max_age: Duration) {
        let (slot, seq, outbox, in_flight) = (
            self.conn.clone(),
            self.sequence.clone(),
            self.outbox.clone(),
            self.in_flight.clone(),
        );
        let (sent, errors, stale, max_age_us) = (
            self.stats_sent.clone(),
            self.stats_errors.clone(),
            self.stats_stale.clone(),
            self.stats_max_age_us.clone(),
        );
        let (sys, comp, stream) = (self.system_id, self.component_id, self.stream);
        std::thread::spawn(move || {
            while let Some(bundle) = outbox.take_counting(&in_flight) {
                for msg in bundle.messages.iter().flatten() {
                    let age = bundle.capture.elapsed();
                    if age > max_age {
                        stale.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    if send(&slot, stream, &seq, sys, comp, msg) {
                        sent.fetch_add(1, Ordering::Relaxed);
                        max_age_us.fetch_max(age.as_micros() as u64, Ordering::Relaxed);
                    } else {
                        errors.fetch_add(1, Ordering::Relaxed);
                    }
                }
                in_flight.fetch_sub(1, Ordering::Relaxed);
            }
        });
    }

    fn spawn_receiver(&mut self, url: String) {
        let (slot, seq, stop, shared, received, reconnects, foreign) = (
            self.conn.clone(),
            self.sequence.clone(),
            self.stop.clone(),
            self.shared.clone(),
            self.stats_received.clone(),
            self.stats_reconnects.clone(),
            self.stats_foreign.clone(),
        );
        let (sys, comp, start, stream, target) = (
            self.system_id,
            self.component_id,
            self.start,
            self.stream,
            self.target_system,
        );
        // Detached: a blocking read (or a reconnection) cannot be interrupted portably, and the
        // thread holds no resource the process needs at exit.
        std::thread::spawn(move || {
            let mut wait = RECONNECT_FIRST;
            let mut up_since = Some(Instant::now());
            while !stop.load(Ordering::Relaxed) {
                let Some(conn) = slot.get() else {
                    // A dropped stream link: open it again, backing off, also when the last
                    // connection dropped soon after it was made (a peer that accepts and closes).
                    if let Some(since) = up_since.take() {
                        if since.elapsed() >= RECONNECT_STABLE {
                            wait = RECONNECT_FIRST;
                        }
                    }
                    std::thread::sleep(wait);
                    wait = (wait * 2).min(RECONNECT_MAX);
                    if let Ok(c) = connect(&url, target, &foreign) {
                        slot.set(Some(c));
                        reconnects.fetch_add(1, Ordering::Relaxed);
                        up_since = Some(Instant::now());
                    }
                    continue;
                };
                let (header, msg) = match conn.recv() {
                    Ok(m) => m,
                    Err(e) => {
                        if stream && stream_lost(&e) {
                            slot.drop_if_current(&conn);
                        } else if !matches!(&e, mavlink::error::MessageReadError::Io(io)
                            if io.kind() == std::io::ErrorKind::TimedOut
                                || io.kind() == std::io::ErrorKind::WouldBlock)
                        {
                            // Garbage: never spin (a timed-out read has waited already).
                            std::thread::sleep(Duration::from_millis(20));
                        }
                        continue;
                    }
                };
                received.fetch_add(1, Ordering::Relaxed);
                let now = Instant::now();
                let Ok(mut s) = shared.lock() else {
                    continue;
                };
                let got = s.receive(&header, &msg, now, now_ns(start), target);
                drop(s);
                if got.foreign {
                    foreign.fetch_add(1, Ordering::Relaxed);
                }
                if let Some(reply) = got.reply {
                    send(&slot, stream, &seq, sys, comp, &reply);
                }
            }
        });
    }

    /// The vehicle's latest position and attitude, when both are fresh.
    pub fn vehicle_state(&self) -> Option<VehicleState> {
        self.shared.lock().ok()?.vehicle_state(Instant::now())
    }

    /// The vehicle's latest ATTITUDE (roll, pitch, yaw), when fresh.
    pub fn attitude(&self) -> Option<(f64, f64, f64)> {
        self.shared.lock().ok()?.attitude(Instant::now())
    }

    /// Microseconds of `capture` on touchdown's clock, the one every message is stamped in.
    pub fn local_time_usec(&self, capture: Instant) -> u64 {
        capture.saturating_duration_since(self.start).as_micros() as u64
    }

    /// Whether the camera delivers frames: the heartbeat says `MAV_STATE_ACTIVE` while it
    /// does, `MAV_STATE_CRITICAL` while it does not.
    pub fn set_camera_ok(&self, ok: bool) {
        self.camera_ok.store(ok, Ordering::Relaxed);
    }

    /// Whether the link can take messages now (a stream link being reopened cannot).
    pub fn is_up(&self) -> bool {
        self.conn.get().is_some()
    }

    /// Hands one frame's target messages to the sender, replacing the previous frame's if it
    /// has not taken them yet; never waits. `capture` is when the frame was captured: each
    /// message is written only while the frame is at most the link's `max_age` old. False when
    /// the link is down (nothing queued).
    pub fn queue(&self, capture: Instant, messages: [Option<MavMessage>; 3]) -> bool {
        if !self.is_up() {
            self.stats_errors
                .fetch_add(messages.iter().flatten().count() as u64, Ordering::Relaxed);
            return false;
        }
        self.outbox.put(Outgoing { capture, messages });
        true
    }

    /// Waits up to `timeout` for the sender to finish what is queued (at the end of a run).
    pub fn flush(&self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while (self.outbox.has_value() || self.in_flight.load(Ordering::Relaxed) > 0)
            && Instant::now() < deadline
        {
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> LinkStats {
        LinkStats {
            targets_sent: self.stats_sent.load(Ordering::Relaxed),
            send_errors: self.stats_errors.load(Ordering::Relaxed),
            stale_dropped: self.stats_stale.load(Ordering::Relaxed),
            replaced: self.outbox.dropped(),
            received: self.stats_received.load(Ordering::Relaxed),
            heartbeats: self.stats_heartbeats.load(Ordering::Relaxed),
            reconnects: self.stats_reconnects.load(Ordering::Relaxed),
            foreign: self.stats_foreign.load(Ordering::Relaxed),
            autopilot: self.shared.lock().ok().and_then(|s| s.autopilot()),
            max_send_age_ms: self.stats_max_age_us.load(Ordering::Relaxed) as f64 / 1000.0,
        }
    }
}

/// LANDING_TARGET with `fields`, stamped `time_usec` (touchdown's clock).
pub fn landing_target_message(fields: &LandingTargetFields, time_usec: u64) -> MavMessage {
    let f = |v: f64| v as f32;
    MavMessage::LANDING_TARGET(LANDING_TARGET_DATA {
        time_usec,
        angle_x: f(fields.angle_x),
        angle_y: f(fields.angle_y),
        distance: f(fields.distance),
        size_x: f(fields.size_x),
        size_y: f(fields.size_y),
        target_num: 0,
        frame: if fields.frame_local_ned {
            MavFrame::MAV_FRAME_LOCAL_NED
        } else {
            MavFrame::MAV_FRAME_BODY_FRD
        },
        x: f(fields.position.x),
        y: f(fields.position.y),
        z: f(fields.position.z),
        q: fields.q.map(f),
        mavtype: LandingTargetType::LANDING_TARGET_TYPE_VISION_FIDUCIAL,
        position_valid: 1,
    })
}

/// TARGET_RELATIVE (body FRD position, its standard deviation, target and sensor
/// quaternions), stamped `timestamp_usec` (touchdown's clock).
pub fn target_relative_message(
    position: &Vector3<f64>,
    std: [f64; 3],
    q_target: [f64; 4],
    q_sensor: [f64; 4],
    timestamp_usec: u64,
) -> MavMessage {
    let f = |v: f64| v as f32;
    MavMessage::TARGET_RELATIVE(TARGET_RELATIVE_DATA {
        timestamp: timestamp_usec,
        x: f(position.x),
        y: f(position.y),
        z: f(position.z),
        pos_std: std.map(f),
        yaw_std: 0.0,
        q_target: q_target.map(f),
        q_sensor: q_sensor.map(f),
        id: 0,
        frame: TargetObsFrame::TARGET_OBS_FRAME_BODY_FRD,
        mavtype: LandingTargetType::LANDING_TARGET_TYPE_VISION_FIDUCIAL,
    })
}

/// VISION_POSITION_ESTIMATE: the vehicle in the landing site's NED frame (north = the marker's
/// +y, origin at its centre), attitude in that frame, stamped `usec` (touchdown's clock). The
/// covariance is left unknown (NaN in its first element, as the message defines).
pub fn vision_position_message(body: &crate::geometry::BodyNed, usec: u64) -> MavMessage {
    let mut covariance = [0.0f32; 21];
    covariance[0] = f32::NAN;
    MavMessage::VISION_POSITION_ESTIMATE(VISION_POSITION_ESTIMATE_DATA {
        usec,
        x: body.north_m as f32,
        y: body.east_m as f32,
        z: body.down_m as f32,
        roll: body.roll as f32,
        pitch: body.pitch as f32,
        yaw: body.yaw as f32,
        covariance,
        reset_counter: 0,
    })
}

impl Drop for MavlinkLink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.outbox.close();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::{TcpListener, TcpStream};

    /// Reads from `stream` until a HEARTBEAT arrives (`None` after `timeout`).
    fn next_heartbeat(stream: &TcpStream, timeout: Duration) -> Option<HEARTBEAT_DATA> {
        stream
            .set_read_timeout(Some(Duration::from_millis(200)))
            .ok()?;
        let mut reader = mavlink::peek_reader::PeekReader::new(stream);
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Ok((_, MavMessage::HEARTBEAT(h))) =
                mavlink::read_v2_msg::<MavMessage, _>(&mut reader)
            {
                return Some(h);
            }
        }
        None
    }

    /// Accepts a connection on `listener` within `timeout`.
    fn accept_within(listener: &TcpListener, timeout: Duration) -> Option<TcpStream> {
        listener.set_nonblocking(true).ok()?;
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Ok((s, _)) = listener.accept() {
                s.set_nonblocking(false).ok()?;
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    /// A link to `address` as the tests use it: ids 1/191, `max_age` 1 s, any autopilot.
    fn open_link(address: &str) -> MavlinkLink {
        MavlinkLink::open(
            address,
            1,
            191,
            Instant::now(),
            Duration::from_secs(1),
            None,
        )
        .unwrap()
    }

    fn target(time_usec: u64) -> MavMessage {
        let fields = LandingTargetFields {
            frame_local_ned: false,
            position: Vector3::new(0.1, 0.2, 5.0),
            distance: 5.0,
            angle_x: 0.02,
            angle_y: 0.04,
            size_x: 0.1,
            size_y: 0.1,
            q: [1.0, 0.0, 0.0, 0.0],
        };
        landing_target_message(&fields, time_usec)
    }

    /// A peer whose first write blocks for `stall` (a TCP peer that stopped reading, its
    /// buffers full), then takes every write; it records what was written and when.
    struct StallingPeer {
        stall: Duration,
        written: Mutex<Vec<(u64, Instant)>>,
    }

    impl MavConnection<MavMessage> for StallingPeer {
        fn recv(&self) -> Result<(MavHeader, MavMessage), mavlink::error::MessageReadError> {
            std::thread::sleep(Duration::from_millis(50));
            Err(mavlink::error::MessageReadError::Io(
                std::io::ErrorKind::WouldBlock.into(),
            ))
        }
        fn send(
            &self,
            _: &MavHeader,
            data: &MavMessage,
        ) -> Result<usize, mavlink::error::MessageWriteError> {
            let stamp = match data {
                MavMessage::LANDING_TARGET(t) => t.time_usec,
                MavMessage::TARGET_RELATIVE(t) => t.timestamp,
                _ => return Ok(0),
            };
            let first = self.written.lock().unwrap().is_empty();
            if first {
                std::thread::sleep(self.stall);
            }
            self.written.lock().unwrap().push((stamp, Instant::now()));
            Ok(0)
        }
        crate::link::transport::mavlink2_only!();
    }

    #[test]
    fn a_peer_that_stops_reading_neither_blocks_the_loop_nor_gets_old_targets() {
        let peer = Arc::new(StallingPeer {
            stall: Duration::from_millis(600),
            written: Mutex::new(Vec::new()),
        });
        let start = Instant::now();
        let max_age = Duration::from_millis(150);
        let mut link = MavlinkLink::with_connection(peer.clone(), false, 1, 191, start);
        link.spawn_sender(max_age);
        // The vision loop at 50 fps for a second: the first write stalls for 0.6 s.
        let mut slowest = Duration::ZERO;
        let mut captures = Vec::new();
        for i in 0..50u64 {
            let capture = Instant::now();
            captures.push(capture);
            let t = Instant::now();
            let relative = target_relative_message(
                &Vector3::new(0.1, 0.2, 5.0),
                [0.01; 3],
                [1.0, 0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0, 0.0],
                i,
            );
            assert!(link.queue(capture, [Some(target(i)), Some(relative), None]));
            slowest = slowest.max(t.elapsed());
            std::thread::sleep(Duration::from_millis(20));
        }
        link.flush(Duration::from_secs(2));
        assert!(
            slowest < Duration::from_millis(50),
            "queue took {slowest:?}"
        );
        let written = peer.written.lock().unwrap().clone();
        let stats = link.stats();
        // The frames queued during the stall were replaced by newer ones, and the second
        // message of the frame whose first write stalled was dropped as too old.
        assert!(stats.replaced >= 10, "{stats:?}");
        assert_eq!(stats.stale_dropped, 1, "{stats:?}");
        // After the stall, the newest frame's: the ones queued meanwhile were replaced.
        assert!(written[1].0 >= 10, "then frame {}", written[1].0);
        // Nothing written late: every message left within max_age of its frame's capture,
        // but the first (its write began in time; the stall is inside it).
        for &(i, when) in &written[1..] {
            let age = when.saturating_duration_since(captures[i as usize]);
            assert!(
                age < max_age + Duration::from_millis(60),
                "frame {i} written {age:?} after capture"
            );
        }
        assert!(written.len() >= 20, "{} written", written.len());
        // Every frame's pair was written, replaced, or (the stalled one's second) dropped.
        assert_eq!(
            written.len() as u64 + 2 * stats.replaced + stats.stale_dropped,
            100,
            "{stats:?}"
        );
    }

    #[test]
    fn a_dropped_tcp_link_comes_back_without_stalling_the_sender() {
        // The "autopilot": a TCP server that restarts (its socket and its port go away).
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let link = open_link(&format!("tcp:127.0.0.1:{port}"));
        let first = accept_within(&listener, Duration::from_secs(5)).expect("connected");
        assert!(next_heartbeat(&first, Duration::from_secs(3)).is_some());
        drop(first);
        drop(listener);
        // While it is down, sending returns at once (counted as not sent), never blocks.
        let mut slowest = Duration::ZERO;
        for _ in 0..20 {
            let t = Instant::now();
            link.queue(Instant::now(), [Some(target(0)), None, None]);
            slowest = slowest.max(t.elapsed());
            std::thread::sleep(Duration::from_millis(50));
        }
        assert!(
            slowest < Duration::from_millis(200),
            "a send took {slowest:?}"
        );
        // The server is back on the same port: the link reconnects and the heartbeat resumes.
        let listener = TcpListener::bind(("127.0.0.1", port)).unwrap();
        let second = accept_within(&listener, Duration::from_secs(15)).expect("reconnected");
        assert!(next_heartbeat(&second, Duration::from_secs(3)).is_some());
        assert!(link.stats().reconnects >= 1, "{:?}", link.stats());
        assert!(link.stats().send_errors >= 1, "{:?}", link.stats());
    }

    #[test]
    fn a_peer_that_accepts_and_closes_at_once_is_retried_with_back_off() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let link = open_link(&format!("tcp:127.0.0.1:{port}"));
        // Accept and close every connection at once for 4 s.
        listener.set_nonblocking(true).unwrap();
        let deadline = Instant::now() + Duration::from_secs(4);
        let mut accepts = 0;
        while Instant::now() < deadline {
            match listener.accept() {
                Ok((s, _)) => {
                    accepts += 1;
                    drop(s);
                }
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
        // Back-off 0.5, 1, 2 s: the first connection and three or so more; a retry loop
        // without back-off made hundreds.
        assert!(accepts <= 6, "{accepts} connections in 4 s");
        assert!(link.stats().reconnects >= 2, "{:?}", link.stats());
    }

    /// A MAVLink 2 datagram of `msg` from system `sys`, component `comp`.
    fn datagram(sys: u8, comp: u8, msg: &MavMessage) -> Vec<u8> {
        let mut bytes = Vec::new();
        let header = MavHeader {
            system_id: sys,
            component_id: comp,
            sequence: 0,
        };
        mavlink::write_v2_msg(&mut bytes, header, msg).unwrap();
        bytes
    }

    fn attitude(boot_ms: u32, roll: f32) -> MavMessage {
        MavMessage::ATTITUDE(mavlink::development::ATTITUDE_DATA {
            time_boot_ms: boot_ms,
            roll,
            pitch: 0.0,
            yaw: 0.0,
            rollspeed: 0.0,
            pitchspeed: 0.0,
            yawspeed: 0.0,
        })
    }

    fn autopilot_heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    /// Receives datagrams on `socket` for `wait`; the LANDING_TARGETs among them.
    fn targets_on(socket: &std::net::UdpSocket, wait: Duration) -> usize {
        socket
            .set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let deadline = Instant::now() + wait;
        let mut n = 0;
        let mut buf = [0u8; 2048];
        while Instant::now() < deadline {
            if let Ok(len) = socket.recv(&mut buf) {
                let mut reader = mavlink::peek_reader::PeekReader::new(&buf[..len]);
                while let Ok((_, m)) = mavlink::read_v2_msg::<MavMessage, _>(&mut reader) {
                    n += usize::from(matches!(m, MavMessage::LANDING_TARGET(_)));
                }
            }
        }
        n
    }

    #[test]
    fn udpin_is_pinned_to_the_autopilot_and_state_comes_from_it_alone() {
        let port = std::net::UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let here = format!("127.0.0.1:{port}");
        let link = open_link(&format!("udpin:{here}"));
        let autopilot = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let intruder = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        // Nobody has spoken yet: a target goes nowhere and is not counted as sent.
        link.queue(Instant::now(), [Some(target(1)), None, None]);
        link.flush(Duration::from_secs(1));
        assert_eq!(link.stats().targets_sent, 0, "{:?}", link.stats());
        // An intruder speaks first, with an ATTITUDE: ignored, and no peer pinned.
        intruder
            .send_to(&datagram(1, 1, &attitude(10, 0.9)), &here)
            .unwrap();
        // The autopilot's heartbeat pins its address; its attitude is taken.
        autopilot
            .send_to(&datagram(1, 1, &autopilot_heartbeat()), &here)
            .unwrap();
        autopilot
            .send_to(&datagram(1, 1, &attitude(100, 0.1)), &here)
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(3);
        while link.attitude().is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!((link.attitude().expect("attitude").0 - 0.1).abs() < 1e-6);
        // Then the intruder, from its own address (even with the autopilot's ids), another
        // system from the autopilot's address, and an older attitude: all ignored.
        intruder
            .send_to(&datagram(1, 1, &attitude(200, 0.9)), &here)
            .unwrap();
        autopilot
            .send_to(&datagram(7, 1, &attitude(300, 0.8)), &here)
            .unwrap();
        autopilot
            .send_to(&datagram(1, 1, &attitude(50, 0.7)), &here)
            .unwrap();
        std::thread::sleep(Duration::from_millis(300));
        assert!((link.attitude().unwrap().0 - 0.1).abs() < 1e-6);
        let stats = link.stats();
        assert!(stats.foreign >= 4, "{stats:?}");
        assert_eq!(stats.autopilot, Some((1, 1)));
        // Targets go to the autopilot, never to the intruder, whatever it sends.
        for i in 0..5 {
            intruder
                .send_to(&datagram(1, 1, &autopilot_heartbeat()), &here)
                .unwrap();
            link.queue(Instant::now(), [Some(target(i)), None, None]);
            std::thread::sleep(Duration::from_millis(30));
        }
        assert!(targets_on(&autopilot, Duration::from_millis(300)) >= 4);
        assert_eq!(targets_on(&intruder, Duration::from_millis(300)), 0);
    }

    #[test]
    fn the_received_state_is_the_autopilots_fresh_finite_and_newest() {
        let t0 = Instant::now();
        let ap = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        let other = MavHeader { system_id: 7, ..ap };
        let position = |boot_ms: u32, x: f32| {
            MavMessage::LOCAL_POSITION_NED(mavlink::development::LOCAL_POSITION_NED_DATA {
                time_boot_ms: boot_ms,
                x,
                y: 2.0,
                z: -5.0,
                vx: 0.0,
                vy: 0.0,
                vz: 0.0,
            })
        };
        let mut s = ReceivedState::default();
        // Before the autopilot's heartbeat nobody's state is taken.
        assert!(s.receive(&ap, &attitude(10, 0.1), t0, 0, None).foreign);
        assert!(!s.receive(&ap, &autopilot_heartbeat(), t0, 0, None).foreign);
        assert_eq!(s.autopilot(), Some((1, 1)));
        assert!(!s.receive(&ap, &attitude(10, 0.1), t0, 0, None).foreign);
        assert!(!s.receive(&ap, &position(10, 3.0), t0, 0, None).foreign);
        let v = s.vehicle_state(t0).expect("fresh state");
        assert_eq!(v.position_ned, Vector3::new(3.0, 2.0, -5.0));
        // Another system, an older stamp, a NaN: ignored (the NaN silently, not as foreign).
        assert!(s.receive(&other, &attitude(20, 0.9), t0, 0, None).foreign);
        assert!(s.receive(&ap, &attitude(5, 0.9), t0, 0, None).foreign);
        assert!(!s.receive(&ap, &attitude(30, f32::NAN), t0, 0, None).foreign);
        assert!((s.attitude(t0).unwrap().0 - 0.1).abs() < 1e-6);
        // An autopilot restarted (its clock far behind) is taken again.
        assert!(!s.receive(&ap, &attitude(40_000, 0.2), t0, 0, None).foreign);
        assert!(!s.receive(&ap, &attitude(100, 0.3), t0, 0, None).foreign);
        assert!((s.attitude(t0).unwrap().0 - 0.3).abs() < 1e-6);
        // State goes stale.
        let late = t0 + VEHICLE_STATE_MAX_AGE + Duration::from_millis(1);
        assert!(s.vehicle_state(late).is_none() && s.attitude(late).is_none());
        // A TIMESYNC request (tc1 = 0) is answered with touchdown's clock, a reply is not.
        let sync = |tc1| {
            MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1,
                ts1: 77,
                target_system: 0,
                target_component: 0,
            })
        };
        match s.receive(&other, &sync(0), t0, 123, None).reply {
            Some(MavMessage::TIMESYNC(t)) => assert_eq!((t.tc1, t.ts1), (123, 77)),
            other => panic!("{other:?}"),
        }
        assert!(s.receive(&other, &sync(5), t0, 123, None).reply.is_none());
    }

    #[test]
    fn a_udpin_datagram_is_admitted_from_the_pinned_peer_alone() {
        use crate::link::transport::admit_datagram;
        let mut peer = None;
        let mut two = datagram(1, 1, &attitude(1, 0.1));
        // Nothing pins before an autopilot's heartbeat, nor a heartbeat of another system.
        assert!(admit_datagram(&mut peer, 5, &two, None).is_none());
        let beat = datagram(1, 1, &autopilot_heartbeat());
        assert!(admit_datagram(&mut peer, 5, &beat, Some(9)).is_none());
        assert_eq!(peer, None);
        // A heartbeat and an attitude in one datagram, garbage between: both read, 5 pinned.
        two.splice(0..0, beat.iter().copied().chain([0xfd, 0x00, 0x13]));
        assert_eq!(
            admit_datagram(&mut peer, 5, &two, None).map(|m| m.len()),
            Some(2)
        );
        assert_eq!(peer, Some(5));
        assert!(admit_datagram(&mut peer, 6, &beat, None).is_none());
        assert_eq!(
            admit_datagram(&mut peer, 5, &[], None).map(|m| m.len()),
            Some(0)
        );
    }

    #[test]
    fn addresses_are_checked_and_translated() {
        assert_eq!(
            parse_address("udpout:127.0.0.1:14550").unwrap(),
            "udpout:127.0.0.1:14550"
        );
        assert_eq!(
            parse_address("tcp:192.168.1.2:5760").unwrap(),
            "tcpout:192.168.1.2:5760"
        );
        assert_eq!(
            parse_address("serial:/dev/ttyAMA0:921600").unwrap(),
            "serial:/dev/ttyAMA0:921600"
        );
        for bad in [
            "",
            "udp:1.2.3.4:5",
            "udpout:host",
            "udpout::5",
            "serial:/dev/tty:0",
            "tcp:h:99999",
        ] {
            assert!(parse_address(bad).is_err(), "{bad}");
        }
    }
}
