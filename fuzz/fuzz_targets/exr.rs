//! EXR frames: `Frame::read_exr_bytes`, the in-memory form of
//! `Frame::read_exr` (both share one reader).
//!
//! With `TOFPIPE_FUZZ_WRITE_EXR_SEEDS=DIR` set, the binary writes small seed
//! files to DIR instead and exits: 32 x 16 pixels with f32, f16 and u32
//! channels in every compression the exr crate writes, as scan lines and as
//! tiles, and one file of two layers, so that each decoder starts from a
//! valid block (the shipped frames are all ZIP16 scan lines of f32).

#![no_main]

use libfuzzer_sys::fuzz_target;
use tofpipe_core::frame::Frame;

fuzz_target!(init: write_seeds_if_asked(), |data: &[u8]| {
    let _ = Frame::read_exr_bytes(data);
});

fn write_seeds_if_asked() {
    let Some(dir) = std::env::var_os("TOFPIPE_FUZZ_WRITE_EXR_SEEDS") else { return };
    let dir = std::path::PathBuf::from(dir);
    std::fs::create_dir_all(&dir).expect("create the seed directory");
    let mut written = 0;
    for (name, compression) in seeds::COMPRESSIONS {
        for (blocks_name, blocks) in [("lines", exr::prelude::Blocks::ScanLines), ("tiles", seeds::tiles())] {
            if let Some(bytes) = seeds::encode(seeds::layers(*compression, blocks, 1)) {
                std::fs::write(dir.join(format!("seed-{name}-{blocks_name}.exr")), bytes).expect("write a seed");
                written += 1;
            }
        }
    }
    if let Some(bytes) = seeds::encode(seeds::layers(exr::prelude::Compression::ZIP1, exr::prelude::Blocks::ScanLines, 2)) {
        std::fs::write(dir.join("seed-zip1-two-layers.exr"), bytes).expect("write a seed");
        written += 1;
    }
    eprintln!("wrote {written} EXR seeds to {}", dir.display());
    std::process::exit(0);
}

mod seeds {
    use exr::prelude::*;

    pub const COMPRESSIONS: &[(&str, Compression)] = &[
        ("none", Compression::Uncompressed),
        ("rle", Compression::RLE),
        ("zip1", Compression::ZIP1),
        ("zip16", Compression::ZIP16),
        ("piz", Compression::PIZ),
        ("pxr24", Compression::PXR24),
        ("b44", Compression::B44),
        ("b44a", Compression::B44A),
        ("dwaa", Compression::DWAA(None)),
        ("dwab", Compression::DWAB(None)),
        ("htj2k32", Compression::HTJ2K32),
        ("htj2k256", Compression::HTJ2K256),
    ];

    const W: usize = 32;
    const H: usize = 16;

    pub fn tiles() -> Blocks {
        Blocks::Tiles(Vec2(16, 8))
    }

    /// `count` layers of three channels (f32 range, f16 amplitude, u32
    /// label), each with its own values.
    pub fn layers(compression: Compression, blocks: Blocks, count: usize) -> Vec<Layer<AnyChannels<FlatSamples>>> {
        (0..count)
            .map(|k| {
                let at = |i: usize| (i + 7 * k) as f32;
                let range = FlatSamples::F32((0..W * H).map(|i| 1.0 + 0.01 * at(i)).collect());
                let amp = FlatSamples::F16((0..W * H).map(|i| f16::from_f32(100.0 + at(i))).collect());
                let label = FlatSamples::U32((0..W * H).map(|i| (i % 5) as u32).collect());
                let list = vec![AnyChannel::new("range", range), AnyChannel::new("amplitude", amp), AnyChannel::new("gt.label", label)];
                let attributes = if count == 1 { LayerAttributes::default() } else { LayerAttributes::named(format!("layer{k}").as_str()) };
                Layer::new(
                    (W, H),
                    attributes,
                    Encoding { compression, blocks, line_order: LineOrder::Increasing },
                    AnyChannels::sort(SmallVec::from_vec(list)),
                )
            })
            .collect()
    }

    /// The file's bytes, or `None` where the exr crate does not write this
    /// combination.
    pub fn encode(layers: Vec<Layer<AnyChannels<FlatSamples>>>) -> Option<Vec<u8>> {
        let mut out = std::io::Cursor::new(Vec::new());
        let bounds = IntegerBounds::new((0, 0), (W, H));
        let image = Image::from_layers(ImageAttributes::new(bounds), layers);
        image.write().non_parallel().to_buffered(&mut out).ok()?;
        Some(out.into_inner())
    }
}
