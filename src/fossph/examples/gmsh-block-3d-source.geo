// The geometry gmsh-block-3d.msh was meshed from, once, with the gmsh Python package:
//   python -c "import gmsh; gmsh.initialize(); gmsh.open('gmsh-block-3d-source.geo');
//              gmsh.model.mesh.generate(3); gmsh.write('gmsh-block-3d.msh'); gmsh.finalize()"
// A 1 x 1 x 0.5 block with a hole of radius 0.2 through it along z.
SetFactory("OpenCASCADE");
Box(1) = {0, 0, 0, 1, 1, 0.5};
Cylinder(2) = {0.5, 0.5, -0.1, 0, 0, 0.7, 0.2};
BooleanDifference(3) = { Volume{1}; Delete; }{ Volume{2}; Delete; };
e = 1e-3;
bottom() = Surface In BoundingBox{-e, -e, -e, 1 + e, 1 + e, e};
top() = Surface In BoundingBox{-e, -e, 0.5 - e, 1 + e, 1 + e, 0.5 + e};
hole() = Surface In BoundingBox{0.3 - e, 0.3 - e, -e, 0.7 + e, 0.7 + e, 0.5 + e};
cold() = Surface In BoundingBox{-e, -e, -e, e, 1 + e, 0.5 + e};
hot() = Surface In BoundingBox{1 - e, -e, -e, 1 + e, 1 + e, 0.5 + e};
front() = Surface In BoundingBox{-e, -e, -e, 1 + e, e, 0.5 + e};
back() = Surface In BoundingBox{-e, 1 - e, -e, 1 + e, 1 + e, 0.5 + e};
Physical Surface("cold") = {cold()};
Physical Surface("hot") = {hot()};
Physical Surface("hole") = {hole()};
Physical Surface("insulated") = {bottom(), top(), front(), back()};
Physical Volume("block") = {3};
Mesh.MeshSizeMax = 0.1;
Mesh.MeshSizeMin = 0.05;
