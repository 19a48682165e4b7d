//! tossnet-real: TossNet on a real robot. Recording sessions of a UR arm (RTDE), an ATI Net
//! F/T box, an OptiTrack Motive capture and a Robotiq gripper are cut into tosses and written
//! as datasets ([`import`]); simulated tosses are written in those vendors' formats
//! ([`export`]) so the importer is tested against a known truth.

#![warn(missing_docs)]

pub mod align;
pub mod calibrate;
pub mod config;
pub mod error;
pub mod export;
pub mod formats;
pub mod import;
pub mod live;
pub mod release;
pub mod resample;
pub mod window;

pub use error::RealError;
