// grizzly_bar.geo: one tapered grizzly bar of the thesis's vibrating screen (docs/validation.md):
// 0.75 m long, 0.012 m high, 0.04 m wide at the back (feed end) tapering linearly to 0.02 m at
// the front (discharge end); rectangular cross-section, vertical sides. Metres.
//
// Body frame (the frame in which the scene's Pose places the bar):
//   origin  the middle of the bottom edge of the back end face;
//   x       along the bar, from the back (x = 0, feed end) to the front tip (x = 0.75), which is
//           the direction the material flows;
//   y       across the bar: the bar spans |y| <= w(x)/2, w(x) = 0.04 - (0.04 - 0.02) x / 0.75;
//   z       up: bottom face z = 0, top (wearing) face z = 0.012.
// The screen scene places bar i at (0, (i + 0.5) 0.08, 0.5) m and tilts it 15 deg about y, so the
// tip end is lower; python/tetwear/model/surface_meshes.py grizzly_bar_surface() uses this same frame.
//
// Physical groups:
//   anchor  the back end face (x = 0): grizzly bars are cantilevered "fingers" bolted at their
//           root to the deck's cross member; the tips are free so that the widening gaps
//           release stuck lumps. A piece worn off the bar's connection to its root is a fragment.
//   (no nowear group: the root face is clamped but particles cannot reach it anyway.)
//
// Volume: 0.75 * 0.012 * (0.04 + 0.02) / 2 = 2.7e-4 m^3.
// Default element size lc = 0.005 m, close to the thesis surface mesh's spacing
// (180 x 5 x 3 segments: 4.2 mm along, 4-8 mm across, 4 mm up).
SetFactory("OpenCASCADE");
// HXT (gmsh's parallel Delaunay) with its optimisation: on these flat shapes the default
// Delaunay algorithm leaves flat slivers (0.002 deg minimum dihedral on thin_plate.geo at the
// default size) that HXT avoids (about 14-18 deg minimum here), and it is faster.
Mesh.Algorithm3D = 10;

L = 0.75;     // length, m
H = 0.012;    // height, m
Wb = 0.04;    // width at the back (x = 0), m
Wf = 0.02;    // width at the front (x = L), m
lc = 0.005;   // default characteristic element length, m

Point(1) = {0, -Wb/2, 0, lc};
Point(2) = {L, -Wf/2, 0, lc};
Point(3) = {L,  Wf/2, 0, lc};
Point(4) = {0,  Wb/2, 0, lc};
Line(1) = {1, 2};
Line(2) = {2, 3};
Line(3) = {3, 4};
Line(4) = {4, 1};
Curve Loop(1) = {1, 2, 3, 4};
Plane Surface(1) = {1};
bar[] = Extrude {0, 0, H} { Surface{1}; };   // bar[1] is the volume
MeshSize{ PointsOf{ Volume{bar[1]}; } } = lc;

eps = 1e-6 * L;  // bounding-box tolerance for picking faces, m
root[] = Surface In BoundingBox{-eps, -Wb, -H, eps, Wb, 2*H};

Physical Volume("bar") = {bar[1]};
Physical Surface("anchor") = {root[]};
