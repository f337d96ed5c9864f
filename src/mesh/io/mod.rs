//! The face-mesh file formats: glTF 2.0 import and export ([`gltf`]) with a
//! structural checker ([`gltf_check`]), Wavefront OBJ with blendshapes
//! ([`obj`]), the marker-site landmarks TOML ([`landmarks`]), and the
//! base64 of glTF data URIs ([`base64`]). Every reader takes hostile input:
//! sizes are limited before allocating and each error names the file.

pub mod base64;
pub mod gltf;
pub mod gltf_check;
pub mod landmarks;
pub mod obj;
