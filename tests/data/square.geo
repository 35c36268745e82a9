// Unit test geometry for mefsim's Gmsh reader: the square [0,10] x [0,10].
// Regenerate: gmsh -2 -format msh22 square.geo -o square_v22.msh
//             gmsh -2 -format msh41 square.geo -o square_v41.msh
lc = 2;
Point(1) = {0, 0, 0, lc};
Point(2) = {10, 0, 0, lc};
Point(3) = {10, 10, 0, lc};
Point(4) = {0, 10, 0, lc};
Line(1) = {1, 2};
Line(2) = {2, 3};
Line(3) = {3, 4};
Line(4) = {4, 1};
Curve Loop(1) = {1, 2, 3, 4};
Plane Surface(1) = {1};
Physical Curve("bottom", 1) = {1};
Physical Curve("right", 2) = {2};
Physical Curve("top", 3) = {3};
Physical Curve("left", 4) = {4};
Physical Surface("tissue", 10) = {1};
