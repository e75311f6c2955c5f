//! The MAVLink 2 connection to the autopilot (the `mavlink` crate, `development` dialect).
//!
//! touchdown is a companion-computer component (`MAV_TYPE_ONBOARD_CONTROLLER`, component 191
//! by default) that sends HEARTBEAT at 1 Hz from its own thread, the target messages from the
//! vision loop, and reads ATTITUDE, LOCAL_POSITION_NED and TIMESYNC from a receive thread.
//! Everything read from the link is untrusted: a message that does not parse is skipped by the
//! MAVLink reader, non-finite values are ignored, and nothing the receive thread does can block
//! the vision loop (it only updates a small shared state under a mutex held for a copy).
//!
//! Stream links (TCP, serial) come back by themselves: when a read hits the end of the stream or
//! an I/O error, or a send fails, the link is marked down and the receive thread opens the
//! address again (every 0.5 s, backing off to 5 s) while the vision loop goes on and counts its
//! messages as not sent; heartbeats resume on the new connection. UDP has no connection to lose.
//!
//! Clocks: touchdown's clock is the time since the link was opened. TIMESYNC requests from the
//! autopilot (tc1 = 0) are answered with that clock; touchdown's own requests (sent with the
//! heartbeat when the autopilot is PX4) give the offset to the autopilot's clock,
//! offset = tc1 − (ts1 + now)/2 from the exchange with the shortest round trip, which stamps
//! PX4 messages in the autopilot's time.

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

use super::{Autopilot, LandingTargetFields, VehicleState};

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

/// What the receive thread has learnt.
#[derive(Clone, Copy, Debug, Default)]
struct Shared {
    attitude: Option<((f64, f64, f64), Instant)>,
    position: Option<(Vector3<f64>, Instant)>,
    /// Autopilot clock − touchdown clock, nanoseconds, from the exchange with the shortest
    /// round trip (the least asymmetric), with that round trip and when it was measured.
    time_offset_ns: Option<i64>,
    best_rtt: Option<(i64, Instant)>,
    /// Our TIMESYNC requests in flight (ts1 values).
    pending: [i64; 4],
}

/// Counters for the report.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct LinkStats {
    /// Target messages sent.
    pub targets_sent: u64,
    /// Sends that failed (link down): reported, retried on the next frame.
    pub send_errors: u64,
    /// Messages received and parsed.
    pub received: u64,
    /// Heartbeats sent.
    pub heartbeats: u64,
    /// Times a dropped stream link (TCP, serial) was opened again.
    pub reconnects: u64,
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

/// Opens the `mavlink` crate's `url` as MAVLink 2.
fn connect(url: &str) -> std::io::Result<Arc<Connection>> {
    let mut conn = mavlink::connect::<MavMessage>(url)?;
    conn.set_protocol_version(MavlinkVersion::V2);
    Ok(Arc::from(conn))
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

/// An open link with its heartbeat and receive threads.
pub struct MavlinkLink {
    conn: Slot,
    /// TCP or serial: reopened when it drops.
    stream: bool,
    shared: Arc<Mutex<Shared>>,
    sequence: Arc<AtomicU8>,
    system_id: u8,
    component_id: u8,
    start: Instant,
    stop: Arc<AtomicBool>,
    stats_sent: Arc<AtomicU64>,
    stats_errors: Arc<AtomicU64>,
    stats_received: Arc<AtomicU64>,
    stats_heartbeats: Arc<AtomicU64>,
    stats_reconnects: Arc<AtomicU64>,
    threads: Vec<JoinHandle<()>>,
    autopilot: Autopilot,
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
    let ok = conn.send(&header, msg).is_ok();
    if !ok && stream {
        slot.drop_if_current(&conn);
    }
    ok
}

impl MavlinkLink {
    /// Opens `address` (see [`parse_address`]) and starts the heartbeat and receive threads.
    /// `start` is the instant touchdown's clock counts from.
    pub fn open(
        address: &str,
        autopilot: Autopilot,
        system_id: u8,
        component_id: u8,
        start: Instant,
    ) -> Result<Self, LinkError> {
        let url = parse_address(address)?;
        let conn = connect(&url).map_err(|source| LinkError::Open {
            address: address.to_owned(),
            source,
        })?;
        let stream = !url.starts_with("udp");
        let mut link = Self {
            conn: Slot::new(conn),
            stream,
            shared: Arc::new(Mutex::new(Shared::default())),
            sequence: Arc::new(AtomicU8::new(0)),
            system_id,
            component_id,
            start,
            stop: Arc::new(AtomicBool::new(false)),
            stats_sent: Arc::new(AtomicU64::new(0)),
            stats_errors: Arc::new(AtomicU64::new(0)),
            stats_received: Arc::new(AtomicU64::new(0)),
            stats_heartbeats: Arc::new(AtomicU64::new(0)),
            stats_reconnects: Arc::new(AtomicU64::new(0)),
            threads: Vec::new(),
            autopilot,
        };
        link.spawn_heartbeat();
        link.spawn_receiver(url);
        Ok(link)
    }

    fn spawn_heartbeat(&mut self) {
        let (conn, seq, stop, shared) = (
            self.conn.clone(),
            self.sequence.clone(),
            self.stop.clone(),
            self.shared.clone(),
        );
        let (sys, comp, start, px4) = (
            self.system_id,
            self.component_id,
            self.start,
            self.autopilot == Autopilot::Px4,
        );
        let beats = self.stats_heartbeats.clone();
        let stream = self.stream;
        self.threads.push(std::thread::spawn(move || {
            let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            });
            let mut next = Instant::now();
            while !stop.load(Ordering::Relaxed) {
                if Instant::now() >= next {
                    if send(&conn, stream, &seq, sys, comp, &heartbeat) {
                        beats.fetch_add(1, Ordering::Relaxed);
                    }
                    if px4 {
                        let ts1 = now_ns(start).max(1);
                        if let Ok(mut s) = shared.lock() {
                            s.pending.rotate_right(1);
                            s.pending[0] = ts1;
                        }
                        let request = MavMessage::TIMESYNC(TIMESYNC_DATA {
                            tc1: 0,
                            ts1,
                            target_system: 0,
                            target_component: 0,
                        });
                        send(&conn, stream, &seq, sys, comp, &request);
                    }
                    next += Duration::from_secs(1);
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }));
    }

    fn spawn_receiver(&mut self, url: String) {
        let (slot, seq, stop, shared, received, reconnects) = (
            self.conn.clone(),
            self.sequence.clone(),
            self.stop.clone(),
            self.shared.clone(),
            self.stats_received.clone(),
            self.stats_reconnects.clone(),
        );
        let (sys, comp, start, stream) =
            (self.system_id, self.component_id, self.start, self.stream);
        // Detached: a blocking read (or a reconnection) cannot be interrupted portably, and the
        // thread holds no resource the process needs at exit.
        std::thread::spawn(move || {
            let mut wait = RECONNECT_FIRST;
            while !stop.load(Ordering::Relaxed) {
                let Some(conn) = slot.get() else {
                    // A dropped stream link: open it again, backing off.
                    match connect(&url) {
                        Ok(c) => {
                            slot.set(Some(c));
                            reconnects.fetch_add(1, Ordering::Relaxed);
                            wait = RECONNECT_FIRST;
                        }
                        Err(_) => {
                            std::thread::sleep(wait);
                            wait = (wait * 2).min(RECONNECT_MAX);
                        }
                    }
                    continue;
                };
                let (_, msg) = match conn.recv() {
                    Ok(m) => m,
                    Err(e) => {
                        if stream && stream_lost(&e) {
                            slot.drop_if_current(&conn);
                        } else {
                            // Garbage or no data yet: never spin.
                            std::thread::sleep(Duration::from_millis(20));
                        }
                        continue;
                    }
                };
                received.fetch_add(1, Ordering::Relaxed);
                let now = Instant::now();
                match msg {
                    MavMessage::ATTITUDE(a) => {
                        let v = (a.roll as f64, a.pitch as f64, a.yaw as f64);
                        if [v.0, v.1, v.2].iter().all(|x| x.is_finite()) {
                            if let Ok(mut s) = shared.lock() {
                                s.attitude = Some((v, now));
                            }
                        }
                    }
                    MavMessage::LOCAL_POSITION_NED(p) => {
                        let v = Vector3::new(p.x as f64, p.y as f64, p.z as f64);
                        if v.iter().all(|x| x.is_finite()) {
                            if let Ok(mut s) = shared.lock() {
                                s.position = Some((v, now));
                            }
                        }
                    }
                    MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                        // A request: answer with our clock.
                        let reply = MavMessage::TIMESYNC(TIMESYNC_DATA {
                            tc1: now_ns(start),
                            ts1: t.ts1,
                            target_system: 0,
                            target_component: 0,
                        });
                        send(&slot, stream, &seq, sys, comp, &reply);
                    }
                    MavMessage::TIMESYNC(t) => {
                        let here = now_ns(start);
                        if let Ok(mut s) = shared.lock() {
                            if t.ts1 > 0 && s.pending.contains(&t.ts1) && here >= t.ts1 {
                                let rtt = here - t.ts1;
                                // The shortest round trip has the least room for asymmetry;
                                // an estimate older than 10 s gives way (clocks drift).
                                let better = s.best_rtt.is_none_or(|(best, when)| {
                                    rtt <= best || when.elapsed() > Duration::from_secs(10)
                                });
                                if rtt < 1_000_000_000 && better {
                                    s.time_offset_ns =
                                        Some(t.tc1.saturating_sub(t.ts1 / 2 + here / 2));
                                    s.best_rtt = Some((rtt, now));
                                }
                            }
                        }
                    }
                    _ => {}
                }
            }
        });
    }

    /// The vehicle's latest position and attitude, when both are fresh.
    pub fn vehicle_state(&self) -> Option<VehicleState> {
        let s = *self.shared.lock().ok()?;
        let (att, ta) = s.attitude?;
        let (pos, tp) = s.position?;
        (ta.elapsed() <= VEHICLE_STATE_MAX_AGE && tp.elapsed() <= VEHICLE_STATE_MAX_AGE).then_some(
            VehicleState {
                position_ned: pos,
                roll_pitch_yaw: att,
            },
        )
    }

    /// The vehicle's latest ATTITUDE (roll, pitch, yaw), when fresh.
    pub fn attitude(&self) -> Option<(f64, f64, f64)> {
        let s = *self.shared.lock().ok()?;
        let (att, t) = s.attitude?;
        (t.elapsed() <= VEHICLE_STATE_MAX_AGE).then_some(att)
    }

    /// Autopilot clock minus touchdown clock (ns), once a TIMESYNC round trip has completed.
    pub fn time_offset_ns(&self) -> Option<i64> {
        self.shared.lock().ok()?.time_offset_ns
    }

    /// Microseconds of `capture` on the autopilot's clock, once TIMESYNC has given the offset.
    pub fn autopilot_time_usec(&self, capture: Instant) -> Option<u64> {
        let local_ns = capture.saturating_duration_since(self.start).as_nanos() as i64;
        let offset = self.time_offset_ns()?;
        Some((local_ns.saturating_add(offset) / 1000).max(0) as u64)
    }

    /// Microseconds of `capture` on touchdown's clock.
    pub fn local_time_usec(&self, capture: Instant) -> u64 {
        capture.saturating_duration_since(self.start).as_micros() as u64
    }

    /// Sends LANDING_TARGET with `fields`, stamped `time_usec`. False when the send failed.
    pub fn send_landing_target(&self, fields: &LandingTargetFields, time_usec: u64) -> bool {
        let f = |v: f64| v as f32;
        let msg = MavMessage::LANDING_TARGET(LANDING_TARGET_DATA {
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
        });
        self.send_counted(&msg)
    }

    /// Sends TARGET_RELATIVE (body FRD position, its standard deviation, target and sensor
    /// quaternions), stamped `timestamp_usec`.
    pub fn send_target_relative(
        &self,
        position: &Vector3<f64>,
        std: [f64; 3],
        q_target: [f64; 4],
        q_sensor: [f64; 4],
        timestamp_usec: u64,
    ) -> bool {
        let f = |v: f64| v as f32;
        let msg = MavMessage::TARGET_RELATIVE(TARGET_RELATIVE_DATA {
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
        });
        self.send_counted(&msg)
    }

    /// Sends VISION_POSITION_ESTIMATE: the vehicle in the landing site's NED frame (north = the
    /// marker's +y, origin at its centre), attitude in that frame, stamped `usec`. The
    /// covariance is left unknown (NaN in its first element, as the message defines).
    pub fn send_vision_position(&self, body: &crate::geometry::BodyNed, usec: u64) -> bool {
        let mut covariance = [0.0f32; 21];
        covariance[0] = f32::NAN;
        let msg = MavMessage::VISION_POSITION_ESTIMATE(VISION_POSITION_ESTIMATE_DATA {
            usec,
            x: body.north_m as f32,
            y: body.east_m as f32,
            z: body.down_m as f32,
            roll: body.roll as f32,
            pitch: body.pitch as f32,
            yaw: body.yaw as f32,
            covariance,
            reset_counter: 0,
        });
        self.send_counted(&msg)
    }

    /// Sends `msg` under this link's ids and counts the outcome.
    fn send_counted(&self, msg: &MavMessage) -> bool {
        let ok = send(
            &self.conn,
            self.stream,
            &self.sequence,
            self.system_id,
            self.component_id,
            msg,
        );
        if ok {
            self.stats_sent.fetch_add(1, Ordering::Relaxed);
        } else {
            self.stats_errors.fetch_add(1, Ordering::Relaxed);
        }
        ok
    }

    /// Counters so far.
    pub fn stats(&self) -> LinkStats {
        LinkStats {
            targets_sent: self.stats_sent.load(Ordering::Relaxed),
            send_errors: self.stats_errors.load(Ordering::Relaxed),
            received: self.stats_received.load(Ordering::Relaxed),
            heartbeats: self.stats_heartbeats.load(Ordering::Relaxed),
            reconnects: self.stats_reconnects.load(Ordering::Relaxed),
        }
    }
}

impl Drop for MavlinkLink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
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

    #[test]
    fn a_dropped_tcp_link_comes_back_without_stalling_the_sender() {
        // The "autopilot": a TCP server that restarts (its socket and its port go away).
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let link = MavlinkLink::open(
            &format!("tcp:127.0.0.1:{port}"),
            Autopilot::Ardupilot,
            1,
            191,
            Instant::now(),
        )
        .unwrap();
        let first = accept_within(&listener, Duration::from_secs(5)).expect("connected");
        assert!(next_heartbeat(&first, Duration::from_secs(3)).is_some());
        drop(first);
        drop(listener);
        // While it is down, sending returns at once (counted as not sent), never blocks.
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
        let mut slowest = Duration::ZERO;
        for _ in 0..20 {
            let t = Instant::now();
            link.send_landing_target(&fields, 0);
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
