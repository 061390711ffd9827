//! A mutation fuzzer for every reader of user input, on stable Rust: valid
//! seed files are mutated (bytes, lengths, header fields, numbers in text,
//! PNG chunks with their CRCs recomputed, PCD size fields) and each input
//! must give a value or an error, never a panic.
//!
//! `make test` runs a short pass (EDGEGRASP_FUZZ_ITERS, default 400 inputs a
//! reader); `make fuzz` runs 100 000 a reader in release mode and prints the
//! inputs per second. Seeded (ChaCha8), so a pass is repeatable; a failing
//! input is written to the temporary folder named in the panic message.

mod common;

use common::{crc32, npy};
use edgegrasp::detector::DetectorConfig;
use edgegrasp::eval::nightly::baseline_from_json;
use edgegrasp::gripper::GripperModel;
use edgegrasp::scene::{Scene, Suite};
use edgegrasp::sensor::{frame, read};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::path::Path;
use std::time::Instant;

struct Fuzz {
    rng: ChaCha8Rng,
}

const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "640.5",
    "18446744073709551616",
    "4294967296",
    "65536",
    "2147483648",
    "-0",
    "1e-320",
    "7000",
];

impl Fuzz {
    fn below(&mut self, n: usize) -> usize {
        (self.rng.next_u64() % n.max(1) as u64) as usize
    }

    fn bytes(&mut self, mut b: Vec<u8>) -> Vec<u8> {
        for _ in 0..1 + self.below(4) {
            let len = b.len();
            match self.below(8) {
                0 if len > 0 => {
                    let i = self.below(len);
                    b[i] ^= 1 << self.below(8);
                }
                1 if len > 0 => {
                    let i = self.below(len);
                    b[i] = [0, 0xff, 0x7f, 0x80, 1][self.below(5)];
                }
                2 => {
                    let i = self.below(len + 1);
                    let n = 1 + self.below(16);
                    let extra: Vec<u8> = (0..n).map(|_| self.rng.next_u64() as u8).collect();
                    b.splice(i..i, extra);
                }
                3 if len > 0 => {
                    let i = self.below(len);
                    let n = (1 + self.below(32)).min(len - i);
                    b.drain(i..i + n);
                }
                4 => b.truncate(self.below(len + 1)),
                5 if len > 0 => {
                    let i = self.below(len);
                    let n = (1 + self.below(64)).min(len - i);
                    let copy = b[i..i + n].to_vec();
                    let at = self.below(len + 1);
                    b.splice(at..at, copy);
                }
                6 if len >= 4 => {
                    // A 32-bit field set to an interesting value (sizes, counts).
                    let i = self.below(len - 3);
                    let v: u32 = [0, 1, u32::MAX, 0x7fff_ffff, 1 << 16, 7000][self.below(6)];
                    b[i..i + 4].copy_from_slice(&v.to_le_bytes());
                }
                _ => {}
            }
        }
        b
    }

    /// Text mutations: numbers replaced, lines dropped or doubled, bytes.
    fn text(&mut self, t: &str) -> Vec<u8> {
        let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
        for _ in 0..1 + self.below(3) {
            if lines.is_empty() {
                break;
            }
            let i = self.below(lines.len());
            match self.below(5) {
                0 | 1 => {
                    // Replace one number of the line.
                    let line = lines[i].clone();
                    let starts: Vec<usize> = line
                        .char_indices()
                        .filter(|&(k, c)| {
                            (c.is_ascii_digit() || c == '-')
                                && (k == 0 || !line.as_bytes()[k - 1].is_ascii_alphanumeric())
                        })
                        .map(|(k, _)| k)
                        .collect();
                    if let Some(&s) = starts.get(self.below(starts.len())) {
                        let end = line[s + 1..]
                            .find(|c: char| {
                                !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-')
                            })
                            .map_or(line.len(), |e| s + 1 + e);
                        let n = NUMBERS[self.below(NUMBERS.len())];
                        lines[i] = format!("{}{n}{}", &line[..s], &line[end..]);
                    }
                }
                2 => {
                    lines.remove(i);
                }
                3 => {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                }
                _ => {
                    let b = self.bytes(lines[i].clone().into_bytes());
                    lines[i] = String::from_utf8_lossy(&b).into_owned();
                }
            }
        }
        let mut out = lines.join("\n").into_bytes();
        if self.below(4) == 0 {
            out = self.bytes(out);
        }
        out
    }

    /// PNG mutations: one chunk's bytes (or length) changed, CRC recomputed,
    /// so the decoder gets past its checksum to the fields behind it.
    fn png(&mut self, b: &[u8]) -> Vec<u8> {
        let mut chunks = Vec::new();
        let mut at = 8;
        while at + 12 <= b.len() {
            let len = u32::from_be_bytes(b[at..at + 4].try_into().unwrap()) as usize;
            if at + 12 + len > b.len() {
                break;
            }
            chunks.push(b[at + 4..at + 8 + len].to_vec()); // type + data
            at += 12 + len;
        }
        if chunks.is_empty() || self.below(4) == 0 {
            return self.bytes(b.to_vec());
        }
        let k = self.below(chunks.len());
        let head = chunks[k][..4].to_vec();
        let data = self.bytes(chunks[k][4..].to_vec());
        chunks[k] = [head, data].concat();
        let mut out = b[..8].to_vec();
        for c in &chunks {
            let mut len = (c.len() - 4) as u32;
            if self.below(20) == 0 {
                len = len.wrapping_add(self.below(9) as u32).wrapping_sub(4);
            }
            out.extend_from_slice(&len.to_be_bytes());
            out.extend_from_slice(c);
            out.extend_from_slice(&crc32(c).to_be_bytes());
        }
        out
    }
}

/// LZF with literal runs only: valid input for the decompressor.
fn lzf_literals(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    for run in data.chunks(32) {
        out.push((run.len() - 1) as u8);
        out.extend_from_slice(run);
    }
    out
}

fn pcd_seeds() -> Vec<Vec<u8>> {
    let (w, h) = (4usize, 3usize);
    let pts: Vec<[f32; 4]> = (0..w * h)
        .map(|i| {
            // A pinhole view (f = 500 px), so the reader can fit intrinsics.
            let rgb = f32::from_bits(0x00ff_8040 + i as u32);
            let (u, v, z) = ((i % w) as f32, (i / w) as f32, 0.8 + 0.01 * i as f32);
            [(u - 1.5) * z / 500.0, (v - 1.0) * z / 500.0, z, rgb]
        })
        .collect();
    let header = |data: &str| {
        format!(
            "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {w}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {}\nDATA {data}\n",
            w * h
        )
    };
    let mut ascii = header("ascii");
    for p in &pts {
        ascii.push_str(&format!("{} {} {} {:e}\n", p[0], p[1], p[2], p[3]));
    }
    let mut binary = header("binary").into_bytes();
    pts.iter()
        .flatten()
        .for_each(|v| binary.extend_from_slice(&v.to_le_bytes()));
    let mut raw = Vec::new();
    for f in 0..4 {
        pts.iter()
            .for_each(|p| raw.extend_from_slice(&p[f].to_le_bytes()));
    }
    let packed = lzf_literals(&raw);
    let mut compressed = header("binary_compressed").into_bytes();
    compressed.extend_from_slice(&(packed.len() as u32).to_le_bytes());
    compressed.extend_from_slice(&(raw.len() as u32).to_le_bytes());
    compressed.extend_from_slice(&packed);
    vec![ascii.into_bytes(), binary, compressed]
}

/// Runs `iters` mutated inputs of `seeds` through `read`; panics (with the
/// input saved) if the reader panics. Returns inputs per second.
fn fuzz(
    name: &str,
    seeds: &[Vec<u8>],
    iters: usize,
    mutate: fn(&mut Fuzz, &[u8]) -> Vec<u8>,
    read: &dyn Fn(&[u8]) -> bool,
) -> f64 {
    let mut f = Fuzz {
        rng: ChaCha8Rng::seed_from_u64(
            name.bytes()
                .fold(7u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64)),
        ),
    };
    // The seeds themselves must be readable inputs.
    for (k, s) in seeds.iter().enumerate() {
        assert!(read(s), "{name}: seed {k} is not readable");
    }
    let t = Instant::now();
    let mut accepted = 0;
    for k in 0..iters {
        let seed = &seeds[f.below(seeds.len())];
        let input = mutate(&mut f, seed);
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&input)));
        accepted += usize::from(matches!(outcome, Ok(true)));
        if outcome.is_err() {
            let path = std::env::temp_dir().join(format!("edgegrasp-fuzz-{name}-{k}.bin"));
            std::fs::write(&path, &input).unwrap();
            panic!(
                "{name}: input {k} panicked the reader; saved to {}",
                path.display()
            );
        }
    }
    let rate = iters as f64 / t.elapsed().as_secs_f64();
    println!(
        "fuzz {name:<16} {iters:>7} inputs, {rate:>9.0} inputs/s, {accepted:>6} read as valid, 0 panics"
    );
    rate
}

fn text_mutator(f: &mut Fuzz, seed: &[u8]) -> Vec<u8> {
    f.text(&String::from_utf8_lossy(seed))
}

fn bytes_mutator(f: &mut Fuzz, seed: &[u8]) -> Vec<u8> {
    f.bytes(seed.to_vec())
}

fn png_mutator(f: &mut Fuzz, seed: &[u8]) -> Vec<u8> {
    f.png(seed)
}

/// PCDs: the header as text, or the payload as bytes.
fn pcd_mutator(f: &mut Fuzz, seed: &[u8]) -> Vec<u8> {
    let split = seed
        .windows(5)
        .position(|w| w == b"DATA ")
        .and_then(|p| {
            seed[p..]
                .iter()
                .position(|&b| b == b'\n')
                .map(|e| p + e + 1)
        })
        .unwrap_or(seed.len());
    if f.below(2) == 0 {
        let mut head = f.text(&String::from_utf8_lossy(&seed[..split]));
        head.push(b'\n');
        head.extend_from_slice(&seed[split..]);
        head
    } else {
        let mut out = seed[..split].to_vec();
        out.extend(f.bytes(seed[split..].to_vec()));
        out
    }
}

fn text(bytes: &[u8]) -> &str {
    std::str::from_utf8(bytes).unwrap_or("\u{fffd}")
}

#[test]
fn no_reader_panics_on_mutated_input() {
    let iters: usize = std::env::var("EDGEGRASP_FUZZ_ITERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(400);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let p = Path::new("input");
    let rgb: Vec<u8> = (0..8 * 6 * 3).map(|i| (i * 37) as u8).collect();
    let mm: Vec<u16> = (0..8 * 6).map(|i| 500 + 7 * i as u16).collect();
    let color = vec![frame::encode_rgb_png(&rgb, 8, 6).unwrap()];
    let depth = vec![frame::encode_u16_png(&mm, 8, 6).unwrap()];
    let f4: Vec<u8> = (0..8 * 6)
        .flat_map(|i| (0.5 + 0.01 * i as f32).to_le_bytes())
        .collect();
    let u2: Vec<u8> = mm.iter().flat_map(|v| v.to_le_bytes()).collect();
    let npys = vec![npy("<f4", "(6, 8)", &f4), npy("<u2", "(6, 8, 1)", &u2)];
    let camera = vec![
        br#"{"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480, "depth_scale": 0.001}"#.to_vec(),
        std::fs::read(root.join("tests/data/real/ucn/camera_params.json")).unwrap(),
    ];
    let suites = ["scenes/smoke.toml", "scenes/nightly.toml"]
        .map(|s| std::fs::read(root.join(s)).unwrap())
        .to_vec();
    let detector = vec![
        toml::to_string(&DetectorConfig::default())
            .unwrap()
            .into_bytes(),
    ];
    let grippers = [
        "gripper_models/franka_hand.toml",
        "gripper_models/robotiq_2f85.toml",
    ]
    .map(|s| std::fs::read(root.join(s)).unwrap())
    .to_vec();
    let suite = Suite::from_file(&root.join("scenes/smoke.toml")).unwrap();
    let scenes = vec![
        edgegrasp::scene::generate::generate(&suite, 1)
            .unwrap()
            .to_json(),
    ];
    let baselines = vec![std::fs::read(root.join("results/baseline.json")).unwrap()];

    let mut rates = Vec::new();
    rates.push(fuzz("color_png", &color, iters, png_mutator, &|b| {
        read::color_from_png(p, b).is_ok()
    }));
    rates.push(fuzz("depth_png", &depth, iters, png_mutator, &|b| {
        read::depth_from_png(p, b, 0.001).is_ok()
    }));
    rates.push(fuzz("npy", &npys, iters, bytes_mutator, &|b| {
        read::depth_from_npy(p, b).is_ok()
    }));
    let pcds = pcd_seeds();
    for (k, name) in ["pcd_ascii", "pcd_binary", "pcd_compressed"]
        .iter()
        .enumerate()
    {
        rates.push(fuzz(name, &pcds[k..k + 1], iters, pcd_mutator, &|b| {
            read::read_pcd_bytes(p, b, None).is_ok()
        }));
    }
    rates.push(fuzz("camera_json", &camera, iters, text_mutator, &|b| {
        read::camera_from_json(p, text(b)).is_ok()
    }));
    rates.push(fuzz("suite_toml", &suites, iters, text_mutator, &|b| {
        Suite::from_toml(text(b)).is_ok()
    }));
    rates.push(fuzz(
        "detector_toml",
        &detector,
        iters,
        text_mutator,
        &|b| DetectorConfig::from_toml(text(b)).is_ok(),
    ));
    rates.push(fuzz("gripper_toml", &grippers, iters, text_mutator, &|b| {
        GripperModel::from_toml(text(b)).is_ok()
    }));
    rates.push(fuzz("scene_json", &scenes, iters, text_mutator, &|b| {
        Scene::from_json(text(b)).is_ok()
    }));
    rates.push(fuzz(
        "baseline_json",
        &baselines,
        iters,
        text_mutator,
        &|b| baseline_from_json(text(b)).is_ok(),
    ));
    assert_eq!(rates.len(), 12);
}
