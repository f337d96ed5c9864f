//! Face meshes: `CpuMesh`, glTF, OBJ import, the procedural head (issues 4-5). Being written.
