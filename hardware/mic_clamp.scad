// Boombox mic clamp: a cup that holds a 27 mm piezo disc against the outside of a bin wall, with a
// cable channel and a snap-in strain-relief clip, so that the disc's thin leads never carry the
// cable's pull.
//
//   openscad -o mic_clamp.stl hardware/mic_clamp.scad
//   openscad -D disc_d=35 -D cable_d=5 -o mic_clamp_35.stl hardware/mic_clamp.scad
//
// How it is used (hardware/README.md, "Assembly"): bond the disc's brass side to the wall (thin
// cyanoacrylate, or a thin adhesive transfer tape), lay the foam pad on the ceramic, press the cup
// over it with double-sided tape on the flange, snap the cable into the clip. The pad presses the
// disc onto the wall by `preload`, so the cup also holds a disc mounted without glue (weaker and less
// repeatable coupling: see the README).
//
// Coordinates: z = 0 is the bin wall's outer surface, the cup rises along +z, the cable leaves along
// +x. Print with the flange on the bed (the roof bridges the cavity); PETG or PLA, 0.2 mm layers.
// All dimensions in mm.

// --- the disc (Murata 7BB-27-4L0: 27 mm brass plate, about 0.54 mm thick with its ceramic) ---
disc_d = 27.0;        // disc (brass plate) diameter
disc_t = 0.6;         // disc thickness, plate and ceramic
solder_h = 1.5;       // height of the solder joints and leads above the ceramic

// --- the pad between the cup's roof and the disc ---
pad_t = 2.0;          // foam pad thickness, uncompressed
preload = 0.5;        // how much the cup compresses the pad (presses the disc on the wall)

// --- the cable ---
cable_d = 4.0;        // outer diameter of the shielded cable
cable_clear = 0.4;    // clearance of the cable in its channel
grip = 0.3;           // the clip's hole is this much smaller than the cable (it grips)
snap = 0.7;           // width of the clip's snap-in opening, as a fraction of cable_d

// --- the cup ---
clear = 0.4;          // radial clearance around the disc
wall = 1.6;           // thickness of the cup's side wall
roof = 1.6;           // thickness of the cup's roof
flange_w = 6.0;       // width of the flange ring taped to the bin wall
flange_t = 1.6;       // flange thickness

// --- the strain-relief clip ---
clip_gap = 4.0;       // from the flange's edge to the clip
clip_len = 8.0;       // length of the clip along the cable
clip_wall = 1.6;      // wall around the cable in the clip
clip_floor = 1.0;     // floor of the clip under the cable

eps = 0.01;           // overlap of cut-outs, for clean (2-manifold) booleans
$fn = 96;

// --- derived ---
cavity_d = disc_d + 2 * clear;
cavity_h = disc_t + solder_h + pad_t - preload;
cup_d = cavity_d + 2 * wall;
cup_h = cavity_h + roof;
flange_d = cup_d + 2 * flange_w;
channel_w = cable_d + cable_clear;                    // the cable channel through the flange and the cup
channel_h = cable_d + cable_clear;
hole_d = cable_d - grip;                              // the clip's hole
clip_x0 = flange_d / 2 + clip_gap;                    // where the clip starts along +x
clip_w = cable_d + 2 * clip_wall;                     // the clip's width
cable_z = clip_floor + hole_d / 2;                    // the cable's axis in the clip
clip_h = cable_z + hole_d / 2 + clip_wall;            // the clip's height above the bin wall

assert(channel_h < cup_h, "the cable is thicker than the cup is tall: raise pad_t or roof, or use a thinner cable");
assert(preload < pad_t, "preload must be less than pad_t");
assert(grip < cable_d / 2, "grip too large for the cable");
assert(snap < 1, "the snap-in opening must be narrower than the cable");

// The cup and its flange, with the cavity open towards the wall and the cable's channel.
module cup() {
    difference() {
        union() {
            cylinder(d = flange_d, h = flange_t);
            cylinder(d = cup_d, h = cup_h);
        }
        // the cavity: the disc, its leads and the pad
        translate([0, 0, -eps]) cylinder(d = cavity_d, h = cavity_h + eps);
        // the channel: the cable lies on the bin wall from inside the cup's side wall out through
        // the flange (the stripped leads go on into the cavity)
        translate([cavity_d / 2 - 1, -channel_w / 2, -eps])
            cube([flange_d / 2 - cavity_d / 2 + 1 + 1, channel_w, channel_h + eps]);
    }
}

// Two rails beside the cable from the flange to the clip.
module rails() {
    for (side = [-1, 1])
        translate([flange_d / 2 - 1.5, side > 0 ? channel_w / 2 : -clip_w / 2, 0])
            cube([clip_x0 - flange_d / 2 + 1.5 + 1, (clip_w - channel_w) / 2, flange_t]);
}

// The clip: a C around the cable, which snaps in from the top.
module clip() {
    translate([clip_x0, 0, 0])
        difference() {
            translate([0, -clip_w / 2, 0]) cube([clip_len, clip_w, clip_h]);
            translate([-eps, 0, cable_z]) rotate([0, 90, 0]) cylinder(d = hole_d, h = clip_len + 2 * eps);
            translate([-eps, -snap * cable_d / 2, cable_z]) cube([clip_len + 2 * eps, snap * cable_d, clip_h]);
        }
}

union() {
    cup();
    rails();
    clip();
}
