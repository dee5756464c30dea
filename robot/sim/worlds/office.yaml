# An office floor: 30 x 20 m, a main corridor running east-west (y 8.5..10.5)
# crossed by a north-south corridor (x 14..16), ten rooms around them.
#
# Frame: x east, y north; metres, degrees. Wall coordinates are centre lines.
# Rooms: sw1, sw2, sw3 (south-west), nw1 meeting room, nw2 open office,
# se1 kitchen, se2 office, ne1 lab, ne2 and ne3 offices. Most rooms have an
# open door to a corridor; a storage room (sw3) is reached through sw2.
# open_deg > 0 swings to the left of the wall's direction, < 0 to the right.
name: office
description: An office floor with ten rooms, two crossing corridors and office furniture.
ceiling_height: 2.7
floor: {texture: carpet, grey: 96, rgb: [92, 98, 112], seed: 3}
ceiling: {texture: panels, grey: 208, rgb: [230, 230, 226], seed: 4}

surfaces:
  outer: {texture: concrete, grey: 170, rgb: [188, 184, 176], seed: 101}
  corridor: {texture: posters, grey: 186, rgb: [206, 204, 194], seed: 102}
  corridor_n: {texture: posters, grey: 180, rgb: [200, 198, 186], seed: 103}
  cross: {texture: panels, grey: 176, rgb: [196, 194, 184], seed: 104}
  partition: {texture: panels, grey: 168, rgb: [190, 188, 176], seed: 105}
  meeting_glass: {texture: glass, grey: 196, rgb: [200, 214, 220], seed: 106}
  kitchen_tiles: {texture: tiles, grey: 200, rgb: [214, 218, 214], seed: 107}
  door_wood: {texture: door, grey: 76, rgb: [110, 74, 44], seed: 111}
  door_dark: {texture: door, grey: 62, rgb: [66, 60, 56], seed: 112}
  door_grey: {texture: door, grey: 96, rgb: [90, 96, 104], seed: 113}
  desk: {texture: wood, grey: 150, rgb: [186, 160, 124], seed: 121}
  desk_dark: {texture: wood, grey: 104, rgb: [122, 90, 62], seed: 122}
  chair: {texture: fabric, grey: 60, rgb: [40, 44, 56], seed: 123}
  chair_red: {texture: fabric, grey: 82, rgb: [140, 40, 40], seed: 124}
  cabinet: {texture: panels, grey: 140, rgb: [140, 144, 150], seed: 125}
  shelf: {texture: wood, grey: 120, rgb: [150, 112, 74], seed: 126}
  counter: {texture: marble, grey: 190, rgb: [204, 200, 194], seed: 127}
  fridge: {texture: plain, grey: 226, rgb: [232, 232, 230], seed: 0}
  couch: {texture: fabric, grey: 90, rgb: [70, 96, 120], seed: 128}
  leaves: {texture: fabric, grey: 72, rgb: [50, 104, 48], seed: 129}
  lab_bench: {texture: concrete, grey: 132, rgb: [128, 130, 126], seed: 130}

start: [2.0, 9.5, 0.0]

walls:
  - {name: outer, points: [[0, 0], [30, 0], [30, 20], [0, 20]], closed: true, thickness: 0.2, surface: outer}
  # Main corridor (y 8.5..10.5), west and east of the crossing.
  - {name: c_s_w, points: [[0, 8.5], [14, 8.5]], thickness: 0.12, surface: corridor}
  - {name: c_s_e, points: [[16, 8.5], [30, 8.5]], thickness: 0.12, surface: {like: corridor, seed: 108}}
  - {name: c_n_w, points: [[0, 10.5], [14, 10.5]], thickness: 0.12, surface: corridor_n}
  - {name: c_n_e, points: [[16, 10.5], [30, 10.5]], thickness: 0.12, surface: {like: corridor_n, seed: 109}}
  # Cross corridor (x 14..16), south and north of the crossing.
  - {name: x_w_s, points: [[14, 0], [14, 8.5]], thickness: 0.12, surface: cross}
  - {name: x_e_s, points: [[16, 0], [16, 8.5]], thickness: 0.12, surface: {like: cross, seed: 110}}
  - {name: x_w_n, points: [[14, 10.5], [14, 20]], thickness: 0.12, surface: {like: cross, seed: 114}}
  - {name: x_e_n, points: [[16, 10.5], [16, 20]], thickness: 0.12, surface: {like: cross, seed: 115}}
  # Partitions between rooms.
  - {name: p_sw12, points: [[5, 0], [5, 8.5]], thickness: 0.12, surface: partition}
  - {name: p_sw23, points: [[10, 0], [10, 8.5]], thickness: 0.12, surface: {like: partition, seed: 116}}
  - {name: p_nw12, points: [[7, 10.5], [7, 20]], thickness: 0.12, surface: meeting_glass}
  - {name: p_se12, points: [[23, 0], [23, 8.5]], thickness: 0.12, surface: kitchen_tiles}
  - {name: p_ne1, points: [[22, 10.5], [22, 20]], thickness: 0.12, surface: {like: partition, seed: 117}}
  - {name: p_ne23, points: [[22, 15], [30, 15]], thickness: 0.12, surface: {like: partition, seed: 118}}

doors:
  # South side of the main corridor (walls run east: right = the rooms).
  - {name: d_sw1, wall: c_s_w, offset: 2.0, width: 0.9, height: 2.05, open_deg: -90, hinge: start, surface: door_wood}
  - {name: d_sw2, wall: c_s_w, offset: 7.0, width: 0.9, height: 2.05, open_deg: -90, hinge: start, surface: door_wood}
  - {name: d_sw3, wall: c_s_w, offset: 11.8, width: 0.9, height: 2.05, open_deg: 0, hinge: end, surface: door_dark}
  - {name: d_se1, wall: c_s_e, offset: 3.0, width: 0.9, height: 2.05, open_deg: -90, hinge: start, surface: door_wood}
  - {name: d_se2, wall: c_s_e, offset: 10.0, width: 0.9, height: 2.05, open_deg: -90, hinge: start, surface: door_grey}
  # North side of the main corridor (walls run east: left = the rooms).
  - {name: d_nw1, wall: c_n_w, offset: 4.0, width: 1.0, height: 2.05, open_deg: 90, hinge: start, surface: door_wood}
  - {name: d_nw2, wall: c_n_w, offset: 10.0, width: 1.0, height: 2.05, open_deg: 90, hinge: start, surface: door_wood}
  - {name: d_nw2b, wall: c_n_w, offset: 12.4, width: 0.9, height: 2.05, open_deg: 0, hinge: end, surface: door_dark}
  - {name: d_ne1, wall: c_n_e, offset: 2.0, width: 1.0, height: 2.05, open_deg: 90, hinge: start, surface: door_grey}
  - {name: d_ne2, wall: c_n_e, offset: 9.0, width: 1.0, height: 2.05, open_deg: 85, hinge: start, surface: door_wood}
  # Cross corridor (walls run north: the west wall's left is the room, the
  # east wall's right is the room).
  - {name: d_se1b, wall: x_e_s, offset: 4.0, width: 0.9, height: 2.05, open_deg: 0, hinge: start, surface: door_dark}
  - {name: d_nw2c, wall: x_w_n, offset: 5.0, width: 0.9, height: 2.05, open_deg: 0, hinge: end, surface: door_dark}
  - {name: d_sw1x, wall: x_w_s, offset: 6.0, width: 0.9, height: 2.05, open_deg: 0, hinge: start, surface: door_grey}
  # Between rooms.
  - {name: d_sw23, wall: p_sw23, offset: 1.5, width: 0.9, height: 2.05, open_deg: 90, hinge: start, surface: door_wood}
  - {name: d_ne23, wall: p_ne23, offset: 4.0, width: 0.9, height: 2.05, open_deg: 90, hinge: start, surface: door_wood}
  # Emergency exit at the east end of the main corridor.
  - {name: d_exit, wall: outer, offset: 38.5, width: 1.0, height: 2.1, open_deg: 0, hinge: start, surface: door_dark}

boxes:
  # sw1: two desks on the west wall, a cabinet, a shelf.
  - {name: sw1_desk1, kind: table, center: [0.6, 2.5], size: [0.8, 1.6], height: 0.75, surface: desk}
  - {name: sw1_chair1, kind: chair, center: [1.35, 2.5], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: sw1_desk2, kind: table, center: [0.6, 5.0], size: [0.8, 1.6], height: 0.75, surface: desk}
  - {name: sw1_chair2, kind: chair, center: [1.35, 5.0], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: sw1_cabinet, kind: cabinet, center: [3.5, 0.4], size: [0.9, 0.45], height: 1.9, surface: cabinet}
  - {name: sw1_shelf, kind: cabinet, center: [4.6, 3.0], size: [0.45, 0.9], height: 1.9, surface: shelf}
  # sw2: a block of two desks facing each other, a cabinet.
  - {name: sw2_desk1, kind: table, center: [7.5, 4.0], size: [1.6, 0.8], height: 0.75, surface: desk_dark}
  - {name: sw2_desk2, kind: table, center: [7.5, 4.8], size: [1.6, 0.8], height: 0.75, surface: desk_dark}
  - {name: sw2_chair1, kind: chair, center: [7.5, 3.3], size: [0.5, 0.5], height: 0.9, surface: chair_red}
  - {name: sw2_chair2, kind: chair, center: [7.5, 5.5], size: [0.5, 0.5], height: 0.9, surface: chair_red}
  - {name: sw2_cabinet, kind: cabinet, center: [5.4, 7.5], size: [0.45, 0.9], height: 1.9, surface: cabinet}
  # sw3: storage shelves.
  - {name: sw3_shelf1, kind: cabinet, center: [13.6, 2.0], size: [0.45, 1.8], height: 2.0, surface: shelf}
  - {name: sw3_shelf2, kind: cabinet, center: [13.6, 4.2], size: [0.45, 1.8], height: 2.0, surface: {like: shelf, seed: 131}}
  - {name: sw3_boxes, kind: cabinet, center: [11.0, 6.5], size: [0.8, 0.6], height: 0.6, surface: {texture: plain, grey: 150, rgb: [176, 146, 104]}}
  # nw1: meeting table with six chairs, a sideboard, a plant.
  - {name: nw1_table, kind: table, center: [3.0, 15.5], size: [1.2, 3.0], height: 0.75, surface: desk_dark}
  - {name: nw1_chair1, kind: chair, center: [1.85, 14.7], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: nw1_chair2, kind: chair, center: [1.85, 15.5], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: nw1_chair3, kind: chair, center: [1.85, 16.3], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: nw1_chair4, kind: chair, center: [4.15, 14.7], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: nw1_chair5, kind: chair, center: [4.15, 15.5], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: nw1_chair6, kind: chair, center: [4.15, 16.3], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: nw1_sideboard, kind: counter, center: [3.5, 19.55], size: [2.0, 0.5], height: 0.9, surface: desk}
  - {name: nw1_plant, kind: plant, center: [6.5, 19.5], size: [0.5, 0.5], height: 1.3, surface: leaves}
  # nw2: open office, four desks with chairs, a cabinet.
  - {name: nw2_desk1, kind: table, center: [9.0, 14.0], size: [1.6, 0.8], height: 0.75, surface: desk}
  - {name: nw2_chair1, kind: chair, center: [9.0, 13.35], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: nw2_desk2, kind: table, center: [12.0, 14.0], size: [1.6, 0.8], height: 0.75, surface: desk}
  - {name: nw2_chair2, kind: chair, center: [12.0, 13.35], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: nw2_desk3, kind: table, center: [9.0, 17.0], size: [1.6, 0.8], height: 0.75, surface: desk}
  - {name: nw2_chair3, kind: chair, center: [9.0, 16.35], size: [0.5, 0.5], height: 0.9, surface: chair_red}
  - {name: nw2_desk4, kind: table, center: [12.0, 17.0], size: [1.6, 0.8], height: 0.75, surface: desk}
  - {name: nw2_chair4, kind: chair, center: [12.0, 16.35], size: [0.5, 0.5], height: 0.9, surface: chair_red}
  - {name: nw2_cabinet, kind: cabinet, center: [7.35, 18.5], size: [0.45, 0.9], height: 1.9, surface: cabinet}
  # se1: kitchen counter, fridge, a table with four chairs, a couch.
  - {name: se1_counter, kind: counter, center: [19.5, 0.4], size: [4.0, 0.6], height: 0.9, surface: counter}
  - {name: se1_fridge, kind: cabinet, center: [22.5, 0.5], size: [0.7, 0.7], height: 1.8, surface: fridge}
  - {name: se1_table, kind: table, center: [19.0, 4.5], size: [1.2, 1.2], height: 0.75, surface: desk}
  - {name: se1_chair_s, kind: chair, center: [19.0, 3.6], size: [0.5, 0.5], height: 0.9, surface: chair_red}
  - {name: se1_chair_n, kind: chair, center: [19.0, 5.4], size: [0.5, 0.5], height: 0.9, surface: chair_red}
  - {name: se1_chair_w, kind: chair, center: [18.1, 4.5], size: [0.5, 0.5], height: 0.9, surface: chair_red}
  - {name: se1_chair_e, kind: chair, center: [19.9, 4.5], size: [0.5, 0.5], height: 0.9, surface: chair_red}
  - {name: se1_couch, kind: couch, center: [22.5, 5.5], size: [0.8, 2.0], height: 0.8, surface: couch}
  # se2: three desks, a cabinet.
  - {name: se2_desk1, kind: table, center: [24.0, 2.5], size: [0.8, 1.6], height: 0.75, surface: desk}
  - {name: se2_chair1, kind: chair, center: [24.75, 2.5], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: se2_desk2, kind: table, center: [29.4, 2.5], size: [0.8, 1.6], height: 0.75, surface: desk}
  - {name: se2_chair2, kind: chair, center: [28.65, 2.5], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: se2_desk3, kind: table, center: [24.0, 5.5], size: [0.8, 1.6], height: 0.75, surface: desk}
  - {name: se2_chair3, kind: chair, center: [24.75, 5.5], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: se2_cabinet, kind: cabinet, center: [29.6, 6.5], size: [0.45, 0.9], height: 1.9, surface: cabinet}
  # ne1: lab benches and tall cabinets.
  - {name: ne1_bench1, kind: counter, center: [19.0, 14.5], size: [3.0, 0.9], height: 0.9, surface: lab_bench}
  - {name: ne1_bench2, kind: counter, center: [19.0, 17.5], size: [3.0, 0.9], height: 0.9, surface: lab_bench}
  - {name: ne1_cabinet1, kind: cabinet, center: [17.5, 19.6], size: [1.8, 0.5], height: 2.0, surface: cabinet}
  - {name: ne1_cabinet2, kind: cabinet, center: [20.5, 19.6], size: [1.8, 0.5], height: 2.0, surface: shelf}
  # ne2: desk, chair, cabinet.
  - {name: ne2_desk, kind: table, center: [28.0, 12.7], size: [1.6, 0.8], height: 0.75, surface: desk_dark}
  - {name: ne2_chair, kind: chair, center: [28.0, 12.05], size: [0.5, 0.5], height: 0.9, surface: chair}
  - {name: ne2_cabinet, kind: cabinet, center: [22.4, 12.5], size: [0.45, 0.9], height: 1.9, surface: cabinet}
  # ne3: lounge corner.
  - {name: ne3_couch, kind: couch, center: [29.4, 17.5], size: [0.8, 2.2], height: 0.8, surface: couch}
  - {name: ne3_table, kind: table, center: [27.5, 17.5], size: [1.0, 1.0], height: 0.45, surface: desk}
  - {name: ne3_plant, kind: plant, center: [22.5, 19.5], size: [0.5, 0.5], height: 1.2, surface: leaves}
  # The corridor's east end.
  - {name: corridor_plant, kind: plant, center: [29.55, 10.1], size: [0.5, 0.5], height: 1.3, surface: leaves}
