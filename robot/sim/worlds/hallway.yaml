# The setting of the Mobi paper (Stanford, 1986): a long hallway with doors on
# both sides, a glass-fronted display case hiding part of one wall, a white
# round pillar where the hallway turns into a lobby with windows.
#
# Frame: x along the hallway (east), y to its north side; metres, degrees.
# Hallway: x 0..44 between the wall centre lines y = 0 and y = 2.4 (2.28 m
# clear). North side rooms end at x = 36, where the lobby opens to the north
# (x 36..48, y 2.4..12.4). The building is one closed outline; rooms behind
# the open doors are walled, closed doors lead nowhere the robot can go.
# Mobi's door rule holds: doors are dark on bright walls (hallway) or bright
# on dark walls (the lobby's brick wall).
name: hallway
description: Mobi's hallway (40+ m, doors on both sides) turning past a white pillar into a lobby.
ceiling_height: 2.7
floor: {texture: tiles, grey: 118, rgb: [158, 148, 130], seed: 1}
ceiling: {texture: panels, grey: 205, rgb: [228, 228, 222], seed: 2}

surfaces:
  hall_south: {texture: posters, grey: 188, rgb: [210, 204, 188], seed: 11}
  hall_north: {texture: posters, grey: 182, rgb: [204, 200, 182], seed: 12}
  hall_end: {texture: panels, grey: 178, rgb: [198, 196, 186], seed: 13}
  room: {texture: panels, grey: 172, rgb: [196, 192, 176], seed: 14}
  door_wood: {texture: door, grey: 78, rgb: [112, 76, 46], seed: 21}
  door_dark: {texture: door, grey: 64, rgb: [72, 62, 56], seed: 22}
  door_blue: {texture: door, grey: 92, rgb: [62, 84, 118], seed: 23}
  door_steel: {texture: door, grey: 208, rgb: [212, 214, 210], seed: 24}
  door_frame_glass: {texture: door, grey: 84, rgb: [70, 72, 76], seed: 25}
  brick: {texture: brick, grey: 104, rgb: [152, 82, 62], seed: 31}
  window: {texture: glass, grey: 214, rgb: [214, 226, 232], seed: 32}
  lobby_west: {texture: posters, grey: 184, rgb: [206, 200, 184], seed: 33}
  white: {texture: plain, grey: 236, rgb: [242, 242, 238], seed: 0}
  case_glass: {texture: glass, grey: 150, rgb: [168, 188, 196], seed: 41}
  case_top: {texture: wood, grey: 96, rgb: [120, 86, 58], seed: 42}
  wood: {texture: wood, grey: 118, rgb: [150, 110, 70], seed: 43}
  laminate: {texture: wood, grey: 150, rgb: [186, 162, 128], seed: 44}
  fabric_blue: {texture: fabric, grey: 88, rgb: [58, 70, 112], seed: 51}
  leaves: {texture: fabric, grey: 74, rgb: [52, 108, 50], seed: 52}
  metal: {texture: panels, grey: 160, rgb: [170, 172, 176], seed: 53}
  steel_cabinet: {texture: panels, grey: 132, rgb: [128, 134, 140], seed: 54}

start: [1.5, 1.2, 0.0]

walls:
  # The building outline, counter-clockwise from the hallway's west end.
  - {name: hall_s, points: [[0, 0], [44, 0]], thickness: 0.12, surface: hall_south}
  - {name: hall_end, points: [[44, 0], [44, 2.4], [48, 2.4]], thickness: 0.12, surface: hall_end}
  - {name: lobby_e, points: [[48, 2.4], [48, 12.4]], thickness: 0.2, surface: brick}
  - {name: lobby_n, points: [[48, 12.4], [36, 12.4]], thickness: 0.12, surface: window}
  - {name: lobby_w, points: [[36, 12.4], [36, 2.4]], thickness: 0.2, surface: lobby_west}
  - {name: hall_n, points: [[36, 2.4], [0, 2.4]], thickness: 0.12, surface: hall_north}
  - {name: hall_w, points: [[0, 2.4], [0, 0]], thickness: 0.2, surface: hall_end}
  # Small rooms behind the open doors.
  - name: room_s3
    points: [[8, 0], [8, -4], [12, -4], [12, 0]]
    thickness: 0.12
    surface: {like: room, seed: 61}
  - name: room_s7
    points: [[27.4, 0], [27.4, -3.6], [31.4, -3.6], [31.4, 0]]
    thickness: 0.12
    surface: {like: room, seed: 62}
  - name: room_n4
    points: [[13.8, 2.4], [13.8, 6.4], [18, 6.4], [18, 2.4]]
    thickness: 0.12
    surface: {like: room, seed: 63}
  - name: room_n8
    points: [[29, 2.4], [29, 6], [33, 6], [33, 2.4]]
    thickness: 0.12
    surface: {like: room, seed: 64}

# open_deg > 0 swings to the left of the wall's direction, < 0 to the right.
# hall_s runs east: left is the hallway, right the rooms (offset = x).
# hall_n runs west from x = 36: left is the hallway, right the rooms (offset =
# 36 - x of the door's east jamb).
doors:
  - {name: s1, wall: hall_s, offset: 1.8, width: 0.9, height: 2.05, open_deg: 0, hinge: start, surface: door_wood}
  - {name: s2, wall: hall_s, offset: 5.6, width: 0.9, height: 2.05, open_deg: 0, hinge: end, surface: door_dark}
  - {name: s3, wall: hall_s, offset: 9.4, width: 1.0, height: 2.05, open_deg: -90, hinge: start, surface: door_wood}
  - {name: s4, wall: hall_s, offset: 13.6, width: 0.9, height: 2.05, open_deg: 0, hinge: start, surface: door_blue}
  - {name: s5, wall: hall_s, offset: 17.2, width: 1.2, height: 2.1, open_deg: 0, hinge: end, surface: door_wood}
  - {name: s6, wall: hall_s, offset: 25.0, width: 0.9, height: 2.05, open_deg: 0, hinge: start, surface: door_dark}
  - {name: s7, wall: hall_s, offset: 28.6, width: 0.9, height: 2.05, open_deg: -85, hinge: end, surface: door_wood}
  - {name: s8, wall: hall_s, offset: 32.4, width: 0.8, height: 2.05, open_deg: 0, hinge: start, surface: door_blue}
  - {name: s9, wall: hall_s, offset: 36.0, width: 0.9, height: 2.05, open_deg: 0, hinge: end, surface: door_wood}
  - {name: s10, wall: hall_s, offset: 40.0, width: 1.0, height: 2.05, open_deg: 0, hinge: start, surface: door_dark}
  - {name: s11, wall: hall_s, offset: 42.4, width: 0.9, height: 2.05, open_deg: 0, hinge: end, surface: door_wood}
  # North side, east to west (x of the east jamb = 36 - offset).
  - {name: n9, wall: hall_n, offset: 1.3, width: 0.9, height: 2.05, open_deg: 0, hinge: start, surface: door_wood}
  - {name: n8, wall: hall_n, offset: 4.7, width: 0.9, height: 2.05, open_deg: -80, hinge: start, surface: door_dark}
  - {name: n7, wall: hall_n, offset: 8.1, width: 1.1, height: 2.1, open_deg: 0, hinge: end, surface: door_wood}
  - {name: n6, wall: hall_n, offset: 11.9, width: 0.9, height: 2.05, open_deg: 0, hinge: start, surface: door_blue}
  - {name: n5, wall: hall_n, offset: 15.5, width: 0.9, height: 2.05, open_deg: 0, hinge: end, surface: door_wood}
  - {name: n4, wall: hall_n, offset: 20.0, width: 1.0, height: 2.05, open_deg: -90, hinge: end, surface: door_wood}
  - {name: n3, wall: hall_n, offset: 24.1, width: 0.9, height: 2.05, open_deg: 0, hinge: start, surface: door_dark}
  - {name: n2, wall: hall_n, offset: 27.9, width: 0.9, height: 2.05, open_deg: 0, hinge: end, surface: door_wood}
  - {name: n1, wall: hall_n, offset: 31.7, width: 0.9, height: 2.05, open_deg: 0, hinge: start, surface: door_blue}
  # The hallway's end, the lobby's entrance and lifts.
  - {name: exit, wall: hall_end, offset: 0.7, width: 1.0, height: 2.1, open_deg: 0, hinge: start, surface: door_dark}
  - {name: entrance, wall: lobby_n, offset: 4.5, width: 1.2, height: 2.2, open_deg: 0, hinge: start, surface: door_frame_glass}
  - {name: lift1, wall: lobby_e, offset: 3.0, width: 1.1, height: 2.1, open_deg: 0, hinge: start, surface: door_steel}
  - {name: lift2, wall: lobby_e, offset: 5.0, width: 1.1, height: 2.1, open_deg: 0, hinge: start, surface: door_steel}

pillars:
  - {name: white_pillar, center: [39.6, 3.3], radius: 0.3, surface: white}

boxes:
  # Hallway: the glass-fronted display case hiding the south wall, a fountain.
  - {name: display_case, kind: display_case, center: [22.0, 0.31], size: [3.0, 0.45], height: 1.1, surface: case_glass, top: case_top}
  - {name: water_fountain, kind: cabinet, center: [35.2, 2.12], size: [0.45, 0.34], height: 1.0, surface: metal}
  # Room s3: desk, chair, cabinet.
  - {name: s3_desk, kind: table, center: [10.8, -3.4], size: [1.6, 0.8], height: 0.75, surface: laminate}
  - {name: s3_chair, kind: chair, center: [10.8, -2.7], size: [0.5, 0.5], height: 0.9, surface: fabric_blue}
  - {name: s3_cabinet, kind: cabinet, center: [8.4, -3.0], size: [0.45, 0.9], height: 1.9, surface: steel_cabinet}
  # Room s7: a small meeting table.
  - {name: s7_table, kind: table, center: [29.4, -2.4], size: [1.2, 0.8], height: 0.75, surface: wood}
  - {name: s7_chair_w, kind: chair, center: [28.5, -2.4], size: [0.5, 0.5], height: 0.9, surface: fabric_blue}
  - {name: s7_chair_e, kind: chair, center: [30.3, -2.4], size: [0.5, 0.5], height: 0.9, surface: fabric_blue}
  # Room n4: desk, chair, shelf.
  - {name: n4_desk, kind: table, center: [16.8, 5.8], size: [1.6, 0.8], height: 0.75, surface: laminate}
  - {name: n4_chair, kind: chair, center: [16.8, 5.05], size: [0.5, 0.5], height: 0.9, surface: fabric_blue}
  - {name: n4_shelf, kind: cabinet, center: [14.2, 5.2], size: [0.45, 1.6], height: 2.0, surface: wood}
  # Room n8: table and cabinet.
  - {name: n8_table, kind: table, center: [30.5, 4.8], size: [1.0, 1.0], height: 0.75, surface: wood}
  - {name: n8_cabinet, kind: cabinet, center: [32.6, 5.3], size: [0.45, 0.9], height: 1.9, surface: steel_cabinet}
  # Lobby: benches, a counter, plants.
  - {name: bench_windows, kind: bench, center: [42.0, 11.75], size: [2.0, 0.5], height: 0.45, surface: wood}
  - {name: bench_west, kind: bench, center: [36.6, 7.5], size: [0.5, 2.0], height: 0.45, surface: wood}
  - {name: bench_middle, kind: bench, center: [41.0, 7.8], size: [1.8, 0.5], height: 0.45, surface: fabric_blue}
  - {name: info_counter, kind: counter, center: [45.5, 9.6], size: [2.4, 0.7], height: 1.05, surface: {like: wood, seed: 45}, top: laminate}
  - {name: plant_nw, kind: plant, center: [36.5, 11.9], size: [0.5, 0.5], height: 1.3, surface: leaves}
  - {name: plant_ne, kind: plant, center: [47.5, 11.9], size: [0.5, 0.5], height: 1.4, surface: {like: leaves, seed: 53}}
  - {name: plant_se, kind: plant, center: [47.5, 3.0], size: [0.5, 0.5], height: 1.2, surface: {like: leaves, seed: 54}}
