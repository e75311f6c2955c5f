//! One frame through the `detect` contract: the detector (searching near the tracker's
//! prediction when tracking), the tracker stepped with what it found, and the contract's
//! [`DetectRecord`] line. `touchdown detect`, `demo` and `run`, the Python bindings and the
//! fuzz targets all drive frames through it, so they cannot drift apart.
//!
//! A frame that fails (a colour family given a gray frame, a size the camera does not have)
//! gives a record with its error, and the tracker still steps, without a measurement: it
//! coasts through the frame as through a miss.

use crate::detector::{Detector, FrameResult};
use crate::image::FrameView;
use crate::io::{DetectRecord, FilteredRecord};
use crate::tracking::{PoseTracker, TrackEstimate};

/// Detection plus optional tracking.
pub struct FramePipeline {
    /// The detector.
    pub detector: Detector,
    /// The tracker, when tracking.
    pub tracker: Option<PoseTracker>,
}

/// What [`FramePipeline::process`] made of one frame.
pub struct Processed {
    /// The `detect` contract's line.
    pub record: DetectRecord,
    /// The detector's result; `None` when the frame failed.
    pub result: Option<FrameResult>,
    /// The tracker's estimate after this frame, with tracking.
    pub track: Option<TrackEstimate>,
}

impl FramePipeline {
    /// Processes frame `index` (named `source`, taken at `time_s` on the frames' clock):
    /// `image` is the frame, or why it could not be read (the record then carries that error).
    pub fn process(
        &mut self,
        index: usize,
        source: String,
        time_s: f64,
        image: Result<FrameView<'_>, String>,
    ) -> Processed {
        // With tracking, search around the predicted pose first.
        let expected = self.tracker.as_ref().and_then(|t| t.predict(time_s));
        let result = image.and_then(|img| {
            self.detector
                .detect_near_frame(&img, expected.as_ref())
                .map_err(|e| e.to_string())
        });
        let measurement = result
            .as_ref()
            .ok()
            .and_then(|r| r.detection.as_ref())
            .map(|d| (d.estimate.marker_to_camera, d.estimate.covariance));
        let track = self
            .tracker
            .as_mut()
            .and_then(|t| t.step(time_s, measurement.as_ref().map(|(p, c)| (p, c.as_ref()))));
        let filtered = self
            .tracker
            .is_some()
            .then(|| FilteredRecord::from_estimate(track.as_ref()));
        match result {
            Ok(r) => Processed {
                record: DetectRecord::from_result(index, source, &r, filtered),
                result: Some(r),
                track,
            },
            Err(e) => Processed {
                record: DetectRecord::failed(index, source, e, filtered),
                result: None,
                track,
            },
        }
    }
}
