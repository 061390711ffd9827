//! A strict reader of organized PCD files (v0.7: `ascii`, `binary`,
//! `binary_compressed`), our own rather than `pcd-rs`, which trusted the
//! header's sizes (panics on short payloads, silent extra points). Every size
//! is checked against the header before anything is allocated, and a payload
//! with fewer or more points than the header declares is an error.

/// The largest decompressed payload accepted (bytes): 16 Mpx of 64-byte points.
const MAX_PAYLOAD: usize = 1 << 30;
/// The largest point record accepted (bytes).
const MAX_RECORD: usize = 1024;

/// One field of the header: `name size type count`.
#[derive(Clone, Debug, PartialEq)]
struct Field {
    name: String,
    size: usize,
    kind: u8,
    count: usize,
}

impl Field {
    fn bytes(&self) -> usize {
        self.size * self.count
    }
}

/// An organized cloud: xyz (m, NaN = no reading) and packed colour `0x00RRGGBB`.
pub struct Cloud {
    pub width: u32,
    pub height: u32,
    pub xyz: Vec<[f32; 3]>,
    /// One packed colour per point; `None` when the file has no rgb/rgba field.
    pub rgb: Option<Vec<u32>>,
}

struct Header {
    fields: Vec<Field>,
    width: usize,
    height: usize,
    points: usize,
    data: String,
}

/// Parses a PCD file; `max_points` bounds width x height.
pub fn parse(bytes: &[u8], max_points: usize) -> Result<Cloud, String> {
    let (header, body) = parse_header(bytes)?;
    if header.height <= 1 {
        return Err(format!(
            "the cloud is not organized (height {}); an image-shaped cloud is needed",
            header.height
        ));
    }
    let n = header
        .width
        .checked_mul(header.height)
        .filter(|&n| n <= max_points)
        .ok_or_else(|| {
            format!(
                "WIDTH x HEIGHT = {} x {} is more than {max_points} points",
                header.width, header.height
            )
        })?;
    if header.points != n {
        return Err(format!(
            "POINTS {} does not equal WIDTH x HEIGHT = {n}",
            header.points
        ));
    }
    let index = |name: &str| header.fields.iter().position(|f| f.name == name);
    let (Some(ix), Some(iy), Some(iz)) = (index("x"), index("y"), index("z")) else {
        let names: Vec<&str> = header.fields.iter().map(|f| f.name.as_str()).collect();
        return Err(format!("FIELDS must include x y z, found {names:?}"));
    };
    for i in [ix, iy, iz] {
        let f = &header.fields[i];
        if f.kind != b'F' || f.count != 1 {
            return Err(format!(
                "field {} must be one float (F 4 or F 8), found TYPE {} COUNT {}",
                f.name, f.kind as char, f.count
            ));
        }
    }
    let irgb = index("rgb").or_else(|| index("rgba"));
    if let Some(i) = irgb {
        let f = &header.fields[i];
        if f.size != 4 || f.count != 1 {
            return Err(format!(
                "field {} must be one packed 4-byte value, found SIZE {} COUNT {}",
                f.name, f.size, f.count
            ));
        }
    }
    let values = match header.data.as_str() {
        "ascii" => read_ascii(&header, body, n)?,
        "binary" => read_binary(&header, body, n, false)?,
        "binary_compressed" => {
            read_binary(&header, &decompress_payload(&header, body, n)?, n, true)?
        }
        other => {
            return Err(format!(
                "DATA must be ascii, binary or binary_compressed, found '{other}'"
            ));
        }
    };
    let column = |i: usize| &values[i];
    let xyz = (0..n)
        .map(|p| {
            [
                column(ix)[p] as f32,
                column(iy)[p] as f32,
                column(iz)[p] as f32,
            ]
        })
        .collect();
    let rgb = irgb.map(|i| column(i).iter().map(|&v| v as u32 & 0x00FF_FFFF).collect());
    Ok(Cloud {
        width: header.width as u32,
        height: header.height as u32,
        xyz,
        rgb,
    })
}

fn parse_header(bytes: &[u8]) -> Result<(Header, &[u8]), String> {
    let mut rest = bytes;
    let mut keys: Vec<(String, Vec<String>)> = Vec::new();
    loop {
        let Some(end) = rest.iter().position(|&b| b == b'\n') else {
            return Err("header ends before its DATA line".into());
        };
        let line = std::str::from_utf8(&rest[..end])
            .map_err(|_| "the header is not text".to_string())?
            .trim();
        rest = &rest[end + 1..];
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut words = line.split_whitespace();
        let key = words.next().unwrap_or_default().to_ascii_uppercase();
        let values: Vec<String> = words.map(str::to_string).collect();
        let is_data = key == "DATA";
        keys.push((key, values));
        if is_data {
            break;
        }
        if keys.len() > 64 {
            return Err("header has more than 64 lines".into());
        }
    }
    let get = |k: &str| -> Result<&Vec<String>, String> {
        keys.iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v)
            .ok_or_else(|| format!("header has no {k} line"))
    };
    let one = |k: &str| -> Result<usize, String> {
        let v = get(k)?;
        match v.as_slice() {
            [x] => x
                .parse::<usize>()
                .map_err(|_| format!("{k} must be a whole number, found '{x}'")),
            _ => Err(format!("{k} must have one value, found {}", v.len())),
        }
    };
    let names = get("FIELDS")?;
    if names.is_empty() || names.len() > 32 {
        return Err(format!(
            "FIELDS must list 1 to 32 fields, found {}",
            names.len()
        ));
    }
    let sizes = get("SIZE")?;
    let types = get("TYPE")?;
    let counts = match get("COUNT") {
        Ok(c) => c.clone(),
        Err(_) => vec!["1".to_string(); names.len()],
    };
    if sizes.len() != names.len() || types.len() != names.len() || counts.len() != names.len() {
        return Err(format!(
            "FIELDS, SIZE, TYPE and COUNT must have one entry per field ({} fields)",
            names.len()
        ));
    }
    let fields = names
        .iter()
        .enumerate()
        .map(|(k, name)| parse_field(name, &sizes[k], &types[k], &counts[k]))
        .collect::<Result<Vec<Field>, String>>()?;
    if fields.iter().map(Field::bytes).sum::<usize>() > MAX_RECORD {
        return Err(format!("a point record is longer than {MAX_RECORD} bytes"));
    }
    let data = get("DATA")?
        .first()
        .cloned()
        .unwrap_or_default()
        .to_ascii_lowercase();
    let header = Header {
        fields,
        width: one("WIDTH")?,
        height: one("HEIGHT")?,
        points: one("POINTS")?,
        data,
    };
    Ok((header, rest))
}

/// One field from its FIELDS, SIZE, TYPE and COUNT entries.
fn parse_field(name: &str, size: &str, kind: &str, count: &str) -> Result<Field, String> {
    let size: usize = size
        .parse()
        .map_err(|_| format!("SIZE of {name} must be a whole number, found '{size}'"))?;
    let kind = match kind {
        "F" => b'F',
        "U" => b'U',
        "I" => b'I',
        t => return Err(format!("TYPE of {name} must be F, U or I, found '{t}'")),
    };
    let valid_size = match kind {
        b'F' => matches!(size, 4 | 8),
        _ => matches!(size, 1 | 2 | 4 | 8),
    };
    if !valid_size {
        return Err(format!(
            "SIZE {size} is not valid for TYPE {} of {name}",
            kind as char
        ));
    }
    let count: usize = count
        .parse()
        .ok()
        .filter(|&c| (1..=MAX_RECORD).contains(&c))
        .ok_or_else(|| format!("COUNT of {name} must be 1 to {MAX_RECORD}, found '{count}'"))?;
    Ok(Field {
        name: name.to_string(),
        size,
        kind,
        count,
    })
}

/// Reads one scalar of a field (little-endian) as f64; packed colours keep their bits.
fn scalar(bytes: &[u8], field: &Field) -> f64 {
    let b = |n: usize| -> [u8; 8] {
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(&bytes[..n]);
        a
    };
    let is_colour = field.name == "rgb" || field.name == "rgba";
    match (field.kind, field.size) {
        (b'F', 4) if is_colour => u32::from_le_bytes(bytes[..4].try_into().unwrap()) as f64,
        (b'F', 4) => f32::from_le_bytes(bytes[..4].try_into().unwrap()) as f64,
        (b'F', _) => f64::from_le_bytes(b(8)),
        (b'U', n) => u64::from_le_bytes(b(n)) as f64,
        (_, 1) => bytes[0] as i8 as f64,
        (_, 2) => i16::from_le_bytes(bytes[..2].try_into().unwrap()) as f64,
        (_, 4) if is_colour => u32::from_le_bytes(bytes[..4].try_into().unwrap()) as f64,
        (_, 4) => i32::from_le_bytes(bytes[..4].try_into().unwrap()) as f64,
        _ => i64::from_le_bytes(b(8)) as f64,
    }
}

/// The first scalar of each field, for every point: `values[field][point]`.
fn read_binary(
    header: &Header,
    body: &[u8],
    n: usize,
    field_major: bool,
) -> Result<Vec<Vec<f64>>, String> {
    let record: usize = header.fields.iter().map(Field::bytes).sum();
    let expected = record * n;
    if body.len() != expected {
        return Err(format!(
            "binary data holds {} bytes, the header's {n} points of {record} bytes need {expected}",
            body.len()
        ));
    }
    let mut offset = 0;
    let mut values = Vec::with_capacity(header.fields.len());
    for f in &header.fields {
        let column = (0..n)
            .map(|p| {
                let at = if field_major {
                    offset * n + p * f.bytes()
                } else {
                    p * record + offset
                };
                scalar(&body[at..at + f.size], f)
            })
            .collect();
        values.push(column);
        offset += f.bytes();
    }
    Ok(values)
}

fn read_ascii(header: &Header, body: &[u8], n: usize) -> Result<Vec<Vec<f64>>, String> {
    let text = std::str::from_utf8(body).map_err(|_| "ascii data is not text".to_string())?;
    let per_point: usize = header.fields.iter().map(|f| f.count).sum();
    let mut values: Vec<Vec<f64>> = header
        .fields
        .iter()
        .map(|_| Vec::with_capacity(n))
        .collect();
    let mut points = 0;
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        if points == n {
            return Err(format!(
                "ascii data holds more than the header's {n} points"
            ));
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        if words.len() != per_point {
            return Err(format!(
                "point {points}: {} values, the fields need {per_point}",
                words.len()
            ));
        }
        let mut w = 0;
        for (k, f) in header.fields.iter().enumerate() {
            let word = words[w];
            let is_colour = f.name == "rgb" || f.name == "rgba";
            let v = if is_colour && f.kind == b'F' {
                // PCL writes packed colours as the float with the same bits.
                word.parse::<f32>().map(|x| x.to_bits() as f64)
            } else {
                word.parse::<f64>()
            }
            .map_err(|_| format!("point {points}: '{word}' is not a number"))?;
            values[k].push(v);
            w += f.count;
        }
        points += 1;
    }
    if points != n {
        return Err(format!(
            "ascii data holds {points} of the header's {n} points"
        ));
    }
    Ok(values)
}

fn decompress_payload(header: &Header, body: &[u8], n: usize) -> Result<Vec<u8>, String> {
    if body.len() < 8 {
        return Err("binary_compressed data is shorter than its 8-byte size header".into());
    }
    let compressed = u32::from_le_bytes(body[0..4].try_into().unwrap()) as usize;
    let raw = u32::from_le_bytes(body[4..8].try_into().unwrap()) as usize;
    let record: usize = header.fields.iter().map(Field::bytes).sum();
    if raw != record * n || raw > MAX_PAYLOAD {
        return Err(format!(
            "binary_compressed data decompresses to {raw} bytes, the header's {n} points of {record} bytes need {}",
            record * n
        ));
    }
    let payload = &body[8..];
    if payload.len() < compressed {
        return Err(format!(
            "binary_compressed data is truncated: {} of {compressed} bytes",
            payload.len()
        ));
    }
    lzf_decompress(&payload[..compressed], raw)
}

/// LZF decompression (the format of liblzf, which PCL uses): a control byte
/// below 32 starts a literal run of ctrl + 1 bytes; otherwise the top three
/// bits (7 = one more length byte) give a back-reference of length + 2 bytes.
/// The output must come to exactly `len` bytes.
pub fn lzf_decompress(input: &[u8], len: usize) -> Result<Vec<u8>, String> {
    let corrupt = |why: &str| format!("corrupt LZF data: {why}");
    let mut out = Vec::with_capacity(len);
    let mut i = 0;
    while i < input.len() {
        let ctrl = input[i] as usize;
        i += 1;
        if ctrl < 32 {
            let run = ctrl + 1;
            if i + run > input.len() {
                return Err(corrupt("literal run past the end"));
            }
            if out.len() + run > len {
                return Err(corrupt("more data than the header declares"));
            }
            out.extend_from_slice(&input[i..i + run]);
            i += run;
        } else {
            let mut run = ctrl >> 5;
            if run == 7 {
                run += *input.get(i).ok_or_else(|| corrupt("length past the end"))? as usize;
                i += 1;
            }
            run += 2;
            let low = *input.get(i).ok_or_else(|| corrupt("offset past the end"))? as usize;
            i += 1;
            let back = ((ctrl & 0x1f) << 8) + low + 1;
            if back > out.len() {
                return Err(corrupt("back-reference before the start"));
            }
            if out.len() + run > len {
                return Err(corrupt("more data than the header declares"));
            }
            let start = out.len() - back;
            for k in 0..run {
                out.push(out[start + k]);
            }
        }
    }
    if out.len() != len {
        return Err(format!(
            "binary_compressed data decompresses to {} bytes, the header declares {len}",
            out.len()
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lzf_literals_and_overlapping_back_references() {
        // "abc" literal, then a back-reference of 5 bytes, 3 back: "abcabcab".
        let data = [2, b'a', b'b', b'c', (3 << 5), 2];
        assert_eq!(lzf_decompress(&data, 8).unwrap(), b"abcabcab");
        assert!(lzf_decompress(&data, 7).is_err(), "too much data");
        assert!(lzf_decompress(&data, 9).is_err(), "too little data");
        assert!(
            lzf_decompress(&[0x20, 5], 2).is_err(),
            "reference before start"
        );
    }

    fn header(fields: &str, data: &str, w: usize, h: usize, points: usize) -> String {
        format!(
            "# .PCD v0.7\nVERSION 0.7\nFIELDS {fields}\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {w}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\nDATA {data}\n"
        )
    }

    #[test]
    fn ascii_and_binary_read_the_same_cloud() {
        let pts = [
            [0.1f32, 0.2, 1.0],
            [f32::NAN, f32::NAN, f32::NAN],
            [0.3, -0.1, 1.5],
            [0.0, 0.0, 2.0],
        ];
        let mut ascii = header("x y z", "ascii", 2, 2, 4);
        for p in &pts {
            ascii.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]).replace("NaN", "nan"));
        }
        let mut binary = header("x y z", "binary", 2, 2, 4).into_bytes();
        for p in &pts {
            p.iter()
                .for_each(|v| binary.extend_from_slice(&v.to_le_bytes()));
        }
        for bytes in [ascii.as_bytes(), &binary[..]] {
            let c = parse(bytes, 100).unwrap();
            assert_eq!((c.width, c.height), (2, 2));
            assert_eq!(c.xyz[2], pts[2]);
            assert!(c.xyz[1][2].is_nan());
            assert!(c.rgb.is_none());
        }
        // One point short and one point too many are both refused.
        assert!(parse(&binary[..binary.len() - 12], 100).is_err());
        let mut longer = binary.clone();
        longer.extend_from_slice(&[0; 12]);
        assert!(parse(&longer, 100).is_err());
        assert!(parse(header("x y z", "binary", 2, 2, 5).as_bytes(), 100).is_err());
        assert!(parse(&binary, 3).is_err(), "above the point cap");
    }
}
