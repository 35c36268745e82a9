//! Gmsh reader and mesh checks (`mesh.file`): any bytes must give a mesh or a GmshError /
//! MeshError (described in the file's terms), never a panic; a valid mesh then goes through
//! the piece and seam checks, quality and renumbering.
#![no_main]
use libfuzzer_sys::fuzz_target;
use mefsim::mesh::{gmsh::parse_gmsh, Mesh};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(g) = parse_gmsh(&text, "fuzz.msh") {
        match Mesh::new(g.nodes.clone(), g.triangles.clone(), g.lines.clone()) {
            Ok(mut m) => {
                if let Err(e) = m.check_glued() {
                    let _ = g.describe(&e);
                }
                let _ = m.quality();
                m.renumber_spatially();
            }
            Err(e) => {
                let _ = g.describe(&e);
            }
        }
    }
});
