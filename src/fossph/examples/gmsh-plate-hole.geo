// a 2 x 1 plate with a hole of radius 0.25 (mesh size h on the plate, hh on the hole: the generated
// particles follow the meshed boundary, so the hole is a polygon of about 2 pi 0.25 / hh sides)
h = 0.1;
hh = 0.03;
Point(1) = {0, 0, 0, h}; Point(2) = {2, 0, 0, h}; Point(3) = {2, 1, 0, h}; Point(4) = {0, 1, 0, h};
Line(1) = {1, 2}; Line(2) = {2, 3}; Line(3) = {3, 4}; Line(4) = {4, 1};
Point(5) = {1, 0.5, 0, hh}; Point(6) = {1.25, 0.5, 0, hh}; Point(7) = {1, 0.75, 0, hh};
Point(8) = {0.75, 0.5, 0, hh}; Point(9) = {1, 0.25, 0, hh};
Circle(5) = {6, 5, 7}; Circle(6) = {7, 5, 8}; Circle(7) = {8, 5, 9}; Circle(8) = {9, 5, 6};
Curve Loop(1) = {1, 2, 3, 4}; Curve Loop(2) = {5, 6, 7, 8};
Plane Surface(1) = {1, 2};
Physical Curve("left") = {4};
Physical Curve("right") = {2};
Physical Curve("sides") = {1, 3};
Physical Curve("hole") = {5, 6, 7, 8};
Physical Surface("plate") = {1};
