//! A frame: named f32 channels of one image, stored as one multi-channel
//! OpenEXR file (scan lines, increasing line order, so the same data gives
//! the same bytes).
//!
//! Channel names (DESIGN.md): `range`, `amplitude`, `intensity`, truth
//! `gt.range`, `gt.depth`, `gt.label`, `gt.normal.X/Y/Z`, optional
//! `confidence`, `gt.range_direct`, `tap0..tap3`.

use crate::error::{CoreError, Result};
use crate::fsutil::write_atomic_with;
use std::collections::BTreeMap;
use std::path::Path;

/// Channel names used across tofpipe.
pub mod channels {
    pub const RANGE: &str = "range";
    pub const AMPLITUDE: &str = "amplitude";
    pub const INTENSITY: &str = "intensity";
    pub const CONFIDENCE: &str = "confidence";
    pub const GT_RANGE: &str = "gt.range";
    pub const GT_RANGE_DIRECT: &str = "gt.range_direct";
    pub const GT_DEPTH: &str = "gt.depth";
    pub const GT_LABEL: &str = "gt.label";
    /// Index of the scene object a pixel sees (`gt.label` = object), -1
    /// elsewhere; only in datasets of scenes with objects.
    pub const GT_OBJECT: &str = "gt.object";
    pub const GT_NORMAL_X: &str = "gt.normal.X";
    pub const GT_NORMAL_Y: &str = "gt.normal.Y";
    pub const GT_NORMAL_Z: &str = "gt.normal.Z";
}

/// What a pixel sees, as stored in the `gt.label` channel (as f32).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Label {
    /// The ray left the scene (an open pipe end): code 0.
    Nothing = 0,
    /// The wall of the pipe run the camera is in, or its straight
    /// continuation through a junction: code 1.
    PipeWall = 1,
    /// The wall of a branch pipe seen through a junction opening, or of a
    /// bend (torus section), or of any other run: code 2.
    BranchOrBend = 2,
    /// A flat wall closing a pipe end: code 3.
    EndWall = 3,
    /// An obstacle (box or plate): code 4.
    Obstacle = 4,
    /// A free-standing object of the scene (a plane, box, cylinder, cone
    /// or sphere of `[[objects]]`; which one is `gt.object`): code 5.
    Object = 5,
}

impl Label {
    pub const ALL: [Label; 6] = [Label::Nothing, Label::PipeWall, Label::BranchOrBend, Label::EndWall, Label::Obstacle, Label::Object];

    pub fn code(self) -> f32 {
        self as u8 as f32
    }

    pub fn from_code(code: f32) -> Option<Label> {
        Label::ALL.into_iter().find(|l| l.code() == code)
    }
}

/// One image of named f32 channels, row-major, `width * height` each.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    channels: BTreeMap<String, Vec<f32>>,
}

impl Frame {
    pub fn new(width: usize, height: usize) -> Self {
        Frame { width, height, channels: BTreeMap::new() }
    }

    /// Adds or replaces a channel.
    pub fn insert(&mut self, name: &str, data: Vec<f32>) -> Result<()> {
        if data.len() != self.width * self.height {
            return Err(CoreError::SizeMismatch { expected_w: self.width, expected_h: self.height, got_w: data.len(), got_h: 1 });
        }
        self.channels.insert(name.to_string(), data);
        Ok(())
    }

    pub fn get(&self, name: &str) -> Option<&[f32]> {
        self.channels.get(name).map(|v| v.as_slice())
    }

    /// The channel, or an error naming it.
    pub fn channel(&self, name: &str) -> Result<&[f32]> {
        self.get(name).ok_or_else(|| CoreError::MissingChannel(name.to_string()))
    }

    pub fn channel_names(&self) -> impl Iterator<Item = &str> {
        self.channels.keys().map(|s| s.as_str())
    }

    /// Value of a channel at (col, row).
    pub fn at(&self, name: &str, col: usize, row: usize) -> Option<f32> {
        self.get(name).map(|c| c[row * self.width + col])
    }

    /// Writes the frame as one multi-channel f32 EXR, atomically. ZIP
    /// compression of scan-line blocks in increasing order: deterministic
    /// bytes, readable by any EXR viewer and by Python's OpenEXR.
    pub fn write_exr(&self, path: &Path) -> Result<()> {
        use exr::prelude::*;
        let list: Vec<AnyChannel<FlatSamples>> =
            self.channels.iter().map(|(name, data)| AnyChannel::new(name.as_str(), FlatSamples::F32(data.clone()))).collect();
        let channels = AnyChannels::sort(SmallVec::from_vec(list));
        let layer = Layer::new(
            (self.width, self.height),
            LayerAttributes::default(),
            Encoding { compression: Compression::ZIP16, blocks: Blocks::ScanLines, line_order: LineOrder::Increasing },
            channels,
        );
        let image = Image::from_layer(layer);
        write_atomic_with(path, |tmp| {
            image.write().non_parallel().to_file(tmp).map_err(|e| CoreError::Exr { path: path.to_path_buf(), message: e.to_string() })
        })
    }

    /// Reads a frame written by [`Frame::write_exr`] (or any scan-line or
    /// tiled EXR whose first layer holds f32, f16 or u32 channels, in any
    /// compression but DWAA/DWAB, up to [`MAX_EXR_SAMPLES`] samples).
    pub fn read_exr(path: &Path) -> Result<Frame> {
        let file = std::fs::File::open(path).map_err(|e| CoreError::io(path, e))?;
        Self::read_exr_from(std::io::BufReader::new(file), path)
    }

    /// Reads a frame from the bytes of an EXR file held in memory, as
    /// [`Frame::read_exr`] does from a file; errors name `<memory>`.
    pub fn read_exr_bytes(bytes: &[u8]) -> Result<Frame> {
        Self::read_exr_from(std::io::Cursor::new(bytes), Path::new("<memory>"))
    }

    /// The reader behind [`Frame::read_exr`] and [`Frame::read_exr_bytes`];
    /// `path` names the source in errors. The header is checked before any
    /// pixel buffer is allocated: a header can claim any image size in a
    /// few bytes, and the EXR reader allocates every layer it describes.
    fn read_exr_from(reader: impl std::io::Read + std::io::Seek, path: &Path) -> Result<Frame> {
        use exr::prelude::*;
        let exr_err = |e: exr::error::Error| CoreError::Exr { path: path.to_path_buf(), message: e.to_string() };
        let chunks = exr::block::read(reader, false).map_err(exr_err)?;
        check_exr_headers(chunks.headers(), path)?;
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_chunks(chunks)
            .map_err(exr_err)?;
        let size = image.layer_data.size;
        let mut frame = Frame::new(size.width(), size.height());
        for ch in image.layer_data.channel_data.list {
            let data: Vec<f32> = match ch.sample_data {
                FlatSamples::F32(v) => v,
                FlatSamples::F16(v) => v.iter().map(|x| x.to_f32()).collect(),
                FlatSamples::U32(v) => v.iter().map(|&x| x as f32).collect(),
            };
            if data.len() != frame.width * frame.height {
                return Err(CoreError::Invalid {
                    path: path.to_path_buf(),
                    message: format!(
                        "EXR channel `{}` holds {} samples, not one per pixel of the {} x {} image",
                        ch.name,
                        data.len(),
                        frame.width,
                        frame.height
                    ),
                });
            }
            frame.insert(&ch.name.to_string(), data)?;
        }
        Ok(frame)
    }
}

/// The most samples (pixels times channels, all layers of a file together)
/// an EXR may hold to be read as a frame: 64 Mi, 256 MiB as f32. A ToF
/// frame holds some 25 000 pixels times 10 to 20 channels.
pub const MAX_EXR_SAMPLES: usize = 1 << 26;

/// Checks the headers of an EXR before its pixels are decoded: the layers
/// together hold at most [`MAX_EXR_SAMPLES`] samples, and no layer is DWAA
/// or DWAB compressed (the exr crate's DWA decoder allocates whatever size
/// the compressed data claims, gigabytes for a corrupt block of a few
/// bytes; tofpipe writes ZIP, and DWA is lossy, unfit for ranges anyway).
/// Errors name the file and the layer.
fn check_exr_headers(headers: &[exr::meta::header::Header], path: &Path) -> Result<()> {
    let invalid = |message: String| CoreError::Invalid { path: path.to_path_buf(), message };
    let mut total: usize = 0;
    for (i, h) in headers.iter().enumerate() {
        let name = h.own_attributes.layer_name.as_ref().map_or_else(|| format!("layer {i}"), |n| format!("layer {i} `{n}`"));
        if matches!(h.compression, exr::compression::Compression::DWAA(_) | exr::compression::Compression::DWAB(_)) {
            return Err(invalid(format!(
                "EXR {name} uses {}, which tofpipe does not read (use ZIP, PIZ or no compression)",
                h.compression
            )));
        }
        let (w, ht, n) = (h.layer_size.width(), h.layer_size.height(), h.channels.list.len());
        let samples = w.checked_mul(ht).and_then(|p| p.checked_mul(n)).unwrap_or(usize::MAX);
        total = total.saturating_add(samples);
        if total > MAX_EXR_SAMPLES {
            let before = if i == 0 || samples > MAX_EXR_SAMPLES { "" } else { " (with the layers before it)" };
            return Err(invalid(format!(
                "EXR {name} is {w} x {ht} pixels with {n} channels{before}: more than the {MAX_EXR_SAMPLES} samples a frame may hold"
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_round_trip_keeps_names_and_values() {
        let dir = tempfile::tempdir().unwrap();
        let mut f = Frame::new(5, 3);
        let ramp: Vec<f32> = (0..15).map(|i| i as f32 * 0.25 - 1.0).collect();
        f.insert("range", ramp.clone()).unwrap();
        f.insert("gt.normal.X", vec![f32::NAN; 15]).unwrap();
        f.insert("gt.label", vec![2.0; 15]).unwrap();
        let p = dir.path().join("f.exr");
        f.write_exr(&p).unwrap();
        let g = Frame::read_exr(&p).unwrap();
        assert_eq!(g.width, 5);
        assert_eq!(g.channel("range").unwrap(), ramp.as_slice());
        assert!(g.channel("gt.normal.X").unwrap().iter().all(|x| x.is_nan()));
        assert_eq!(g.at("gt.label", 4, 2), Some(2.0));
        assert!(matches!(g.channel("tap0"), Err(CoreError::MissingChannel(_))));
    }

    /// The bytes of a small EXR written by `write_exr`, with its data window
    /// widened to `width` pixels in the header alone (as a corrupt or
    /// hostile file can).
    fn exr_claiming_width(width: i32) -> Vec<u8> {
        let dir = tempfile::tempdir().unwrap();
        let mut f = Frame::new(4, 3);
        f.insert("range", vec![1.5; 12]).unwrap();
        let p = dir.path().join("f.exr");
        f.write_exr(&p).unwrap();
        let mut bytes = std::fs::read(&p).unwrap();
        let key = b"dataWindow\0box2i\0\x10\0\0\0";
        let at = bytes.windows(key.len()).position(|w| w == key).unwrap() + key.len();
        // box2i: xmin, ymin, xmax, ymax.
        bytes[at + 8..at + 12].copy_from_slice(&(width - 1).to_le_bytes());
        bytes
    }

    #[test]
    fn exr_bytes_read_like_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let mut f = Frame::new(3, 2);
        f.insert("amplitude", vec![7.0, 8.0, 9.0, 1.0, 2.0, 3.0]).unwrap();
        let p = dir.path().join("f.exr");
        f.write_exr(&p).unwrap();
        assert_eq!(Frame::read_exr_bytes(&std::fs::read(&p).unwrap()).unwrap(), f);
        let e = Frame::read_exr_bytes(b"not an exr").unwrap_err().to_string();
        assert!(e.starts_with("<memory>: EXR error: "), "{e}");
        let e = Frame::read_exr(&dir.path().join("missing.exr")).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}: ", dir.path().join("missing.exr").display())), "{e}");
    }

    /// Found by the `exr` fuzz target: a header claiming a data window of
    /// 721 million by 6 pixels made the reader allocate 17 GB. The size is
    /// now checked against the limit before any pixel buffer is allocated.
    #[test]
    fn oversized_exr_header_is_rejected_before_allocating() {
        let width = (MAX_EXR_SAMPLES / 3 + 1) as i32;
        let e = Frame::read_exr_bytes(&exr_claiming_width(width)).unwrap_err();
        assert!(matches!(e, CoreError::Invalid { .. }), "{e:?}");
        let msg = e.to_string();
        assert_eq!(
            msg,
            format!(
                "<memory>: EXR layer 0 is {width} x 3 pixels with 1 channels: more than the {MAX_EXR_SAMPLES} samples a frame may hold"
            )
        );
        // The width of the fuzzer's input.
        let e = Frame::read_exr_bytes(&exr_claiming_width(721_420_296)).unwrap_err().to_string();
        assert!(e.contains("721420296 x 3 pixels with 1 channels"), "{e}");
        // Widening within the limit is no size error (the blocks then do not
        // match the header, which the EXR reader reports or fills in).
        let e = Frame::read_exr_bytes(&exr_claiming_width(64)).map(|f| f.width);
        assert!(!matches!(e, Err(CoreError::Invalid { .. })), "{e:?}");
    }

    /// Found by the `exr` fuzz target: a DWAB tile whose section sizes
    /// claim gigabytes made the exr crate's DWA decoder allocate 4 GiB
    /// (fuzz/regressions/exr/). DWA-compressed files are now refused from
    /// the header, before any block is decoded.
    #[test]
    fn dwa_compressed_exr_is_refused_from_the_header() {
        use exr::prelude::*;
        for compression in [Compression::DWAA(None), Compression::DWAB(None)] {
            let data: Vec<f32> = (0..32 * 16).map(|i| 1.0 + i as f32 * 0.01).collect();
            let layer = Layer::new(
                (32, 16),
                LayerAttributes::default(),
                Encoding { compression, blocks: Blocks::ScanLines, line_order: LineOrder::Increasing },
                AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new("range", FlatSamples::F32(data))])),
            );
            let mut bytes = std::io::Cursor::new(Vec::new());
            Image::from_layer(layer).write().non_parallel().to_buffered(&mut bytes).unwrap();
            let e = Frame::read_exr_bytes(bytes.get_ref()).unwrap_err();
            assert!(matches!(e, CoreError::Invalid { .. }), "{e:?}");
            assert_eq!(
                e.to_string(),
                format!("<memory>: EXR layer 0 uses {compression}, which tofpipe does not read (use ZIP, PIZ or no compression)")
            );
        }
    }

    #[test]
    fn wrong_channel_length_is_rejected() {
        let mut f = Frame::new(4, 4);
        assert!(f.insert("range", vec![0.0; 15]).is_err());
    }

    #[test]
    fn label_codes_round_trip() {
        for l in Label::ALL {
            assert_eq!(Label::from_code(l.code()), Some(l));
        }
        assert_eq!(Label::from_code(9.0), None);
    }
}
