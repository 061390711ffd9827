//! The MJCF of a scene: table (or bin), objects on free joints, the gripper
//! parked out of the way and hidden from the camera, the camera.

use super::{SceneCamera, SceneObject, Support, objects::TABLE_RGBA};
use crate::gripper::{GRIPPER_BODIES, GripperModel};

/// The table top: z = 0 is its surface, the workspace centre is the origin.
pub const TABLE_HALF: [f64; 3] = [0.4, 0.3, 0.02];
/// Bin walls: inner half sizes along x and y, height (m).
pub const BIN_INNER: [f64; 2] = [0.2, 0.15];
pub const BIN_HEIGHT: f64 = 0.08;
/// Sliding friction of the table top, and of the bin's walls (MuJoCo's
/// default geom friction); the rapier world copies both.
pub const TABLE_FRICTION: f64 = 0.8;
pub const WALL_FRICTION: f64 = 1.0;
/// Where the gripper waits, far above the table.
pub const GRIPPER_PARK: [f64; 3] = [0.0, 0.0, 1.5];

/// Walls around the workspace: (inner half x, inner half y, height).
pub type Walls = (f64, f64, f64);

/// The four 1 cm thick wall boxes round the workspace: (centre, half sizes).
pub fn wall_boxes((hx, hy, height): Walls) -> [([f64; 3], [f64; 3]); 4] {
    let (t, h) = (0.01, height / 2.0);
    [
        ([0.0, hy + t, h], [hx + 2.0 * t, t, h]),
        ([0.0, -hy - t, h], [hx + 2.0 * t, t, h]),
        ([hx + t, 0.0, h], [t, hy, h]),
        ([-hx - t, 0.0, h], [t, hy, h]),
    ]
}

fn walls_xml(name: &str, walls: Walls) -> String {
    let [r, g, b, _] = TABLE_RGBA;
    wall_boxes(walls)
    .iter()
    .enumerate()
    .map(|(k, ([x, y, z], [sx, sy, h]))| {
        format!(r#"<geom name="{name}_{k}" type="box" pos="{x} {y} {z}" size="{sx} {sy} {h}" rgba="{} {} {} 1" friction="{WALL_FRICTION} 0.005 0.0001"/>"#, r * 0.8, g * 0.8, b * 0.8)
    })
    .collect::<Vec<_>>()
    .join("\n    ")
}

/// The drop box's four walls as inward-facing planes at its inner half
/// sizes (x, y), with the parked gripper's bodies kept out of their
/// contacts: MuJoCo's planes are unbounded, the drop box only ever holds
/// falling objects, and a plane's contacts are analytic where a wall box's
/// with a cylinder go through MPR several times a step (`multiccd`). Wall
/// boxes cost twice the collision time of a pile's first settling phase and
/// let one pile in 32 of a test suite diverge in its first 0.07 s.
fn drop_box_xml([hx, hy]: [f64; 2]) -> (String, String) {
    let walls = [
        ([0.0, hy], [0.0, -1.0]),
        ([0.0, -hy], [0.0, 1.0]),
        ([hx, 0.0], [-1.0, 0.0]),
        ([-hx, 0.0], [1.0, 0.0]),
    ]
    .iter()
    .enumerate()
    .map(|(k, ([x, y], [nx, ny]))| {
        format!(r#"<geom name="drop_box_{k}" type="plane" pos="{x} {y} 0" zaxis="{nx} {ny} 0" size="0 0 1" friction="{WALL_FRICTION} 0.005 0.0001"/>"#)
    })
    .collect::<Vec<_>>()
    .join("\n    ");
    let excluded = GRIPPER_BODIES
        .iter()
        .map(|b| format!(r#"<exclude body1="world" body2="{b}"/>"#))
        .collect::<Vec<_>>()
        .join("\n    ");
    (walls, excluded)
}

/// The MJCF of a scene. `drop_box` is the inner half size (x, y) of the
/// pile's temporary drop box ([`drop_box_xml`]), for settling only.
///
/// Physics settings: 2 ms steps; elliptic friction cones with impratio 10;
/// `multiccd` (several contact points between convex geoms: without it a
/// cylinder standing on a box touches at one point and wobbles for ever);
/// condim 6 on object geoms (torsional and rolling friction, or round
/// objects roll for ever); contacts stiffer than MuJoCo's default (solref
/// 5 ms, solimp 0.95-0.99), so resting objects sink well under 2 mm; a
/// little damping on the free joints, like air drag (0.002 N s/m).
///
/// No shadow map (`shadowsize` 0): a depth camera sees no shadows, and
/// MuJoCo's default 4096² map took 35 of the renderer's 38 ms set-up per
/// scene on llvmpipe.
pub fn scene_mjcf(
    support: &Support,
    objects: &[SceneObject],
    drop_box: Option<[f64; 2]>,
    camera: &SceneCamera,
    gripper: &GripperModel,
) -> String {
    let [tx, ty, tz] = TABLE_HALF;
    let [r, g, b, a] = TABLE_RGBA;
    // The table top collides as a plane: MuJoCo 2.2 gives a cylinder standing
    // on a plane several contact points but only one on a box, and on one
    // point it spins for ever. The box below is for looks only.
    let mut world = vec![
        format!(
            r#"<geom name="table" type="plane" size="{tx} {ty} 0.01" rgba="{r} {g} {b} {a}" friction="{TABLE_FRICTION} 0.01 0.0002" condim="6"/>"#
        ),
        format!(
            r#"<geom name="table_body" type="box" pos="0 0 {}" size="{tx} {ty} {tz}" rgba="{r} {g} {b} {a}" contype="0" conaffinity="0"/>"#,
            -tz - 0.0005
        ),
    ];
    if *support == Support::Bin {
        world.push(walls_xml("bin", (BIN_INNER[0], BIN_INNER[1], BIN_HEIGHT)));
    }
    let mut excluded = String::new();
    if let Some(half) = drop_box {
        let (walls, exclude) = drop_box_xml(half);
        world.push(walls);
        excluded = format!("\n  <contact>\n    {exclude}\n  </contact>");
    }
    for o in objects {
        let ([x, y, z], [qw, qx, qy, qz]) = (o.pos, o.quat);
        world.push(format!(
            r#"<body name="{}" pos="{x} {y} {z}" quat="{qw} {qx} {qy} {qz}"><joint type="free" damping="0.002"/>{}</body>"#,
            o.body,
            o.def.mjcf_geoms(&o.body)
        ));
    }
    let grip = gripper.to_mjcf(GRIPPER_PARK);
    world.push(grip.worldbody);
    let [cx, cy, cz] = camera.pos;
    let ax = camera.xyaxes.map(|v| v.to_string()).join(" ");
    world.push(format!(
        r#"<camera name="camera" pos="{cx} {cy} {cz}" xyaxes="{ax}" fovy="{}"/>"#,
        camera.fovy_deg
    ));
    format!(
        r#"<mujoco model="edgegrasp_scene">
  <option timestep="{timestep}" cone="elliptic" impratio="10" jacobian="sparse">
    <flag multiccd="enable"/>
  </option>
  <size njmax="{njmax}" nconmax="{nconmax}"/>
  <statistic extent="1" center="0 0 0"/>
  <default>
    <geom solref="0.005 1" solimp="0.95 0.99 0.001"/>
  </default>
  <visual>
    <global offwidth="{w}" offheight="{h}"/>
    <quality shadowsize="0"/>
    <map znear="0.01" zfar="20"/>
    <headlight ambient=".35 .35 .35" diffuse=".55 .55 .55" specular=".1 .1 .1"/>
  </visual>
  <worldbody>
    <light name="top" pos="0.3 -0.4 2.0" dir="-0.15 0.2 -1" diffuse=".4 .4 .4"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="3 3 0.1" rgba=".3 .3 .32 1"/>
    {world}
  </worldbody>
  <actuator>
    {act}
  </actuator>
  <equality>
    {eq}
  </equality>{excluded}
</mujoco>
"#,
        timestep = crate::sim::trial::DEFAULT_TIMESTEP,
        w = camera.width,
        h = camera.height,
        // MuJoCo 2.2 sizes mjData by these, one array by njmax squared, and
        // clears it all on every reset: grow with the scene, with room to
        // spare (settled piles of 5-15 objects peaked at 38 rows and 6.3
        // contacts an object, the hand adds about 50 rows). 300 + 150 an
        // object made a 15-object scene's mjData 60 MB: 46 ms to make,
        // 12 ms to reset before each trial.
        njmax = 200 + 80 * objects.len(),
        nconmax = 50 + 25 * objects.len(),
        world = world.join("\n    "),
        act = grip.actuator,
        eq = grip.equality,
    )
}
