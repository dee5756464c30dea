# The setting of the Jose paper (UBC, 2001): a reception room with groups of
# people talking, a buffet, high cocktail tables, and the robot's home base
# by the west wall where the tray is refilled.
#
# Frame: x east, y north; metres, degrees. The room is 12 x 10 m between the
# wall centre lines. People in a group stand 0.8-1.0 m apart (centre to
# centre) and face the group's centre unless facing_deg says otherwise.
name: reception
description: A 12 x 10 m reception room with four groups of people, tables and a home base.
ceiling_height: 3.0
floor: {texture: carpet, grey: 84, rgb: [120, 44, 42], seed: 5}
ceiling: {texture: panels, grey: 212, rgb: [234, 230, 222], seed: 6}

surfaces:
  wall_art: {texture: posters, grey: 182, rgb: [214, 204, 184], seed: 201}
  wall_panels: {texture: panels, grey: 176, rgb: [206, 196, 176], seed: 202}
  wall_wood: {texture: wood, grey: 112, rgb: [140, 100, 66], seed: 203}
  door_dark: {texture: door, grey: 66, rgb: [80, 56, 40], seed: 211}
  door_light: {texture: door, grey: 204, rgb: [222, 216, 204], seed: 212}
  linen: {texture: fabric, grey: 228, rgb: [238, 236, 230], seed: 221}
  high_table: {texture: fabric, grey: 44, rgb: [34, 34, 40], seed: 222}
  side_table: {texture: wood, grey: 120, rgb: [150, 108, 70], seed: 223}
  leaves: {texture: fabric, grey: 72, rgb: [48, 102, 50], seed: 224}
  counter: {texture: marble, grey: 188, rgb: [206, 202, 196], seed: 225}

start: [0.9, 5.0, 0.0]
home: {pose: [0.9, 5.0, 0.0], size: [0.8, 0.8]}

walls:
  - {name: south, points: [[0, 0], [12, 0]], thickness: 0.2, surface: wall_panels}
  - {name: east, points: [[12, 0], [12, 10]], thickness: 0.2, surface: wall_wood}
  - {name: north, points: [[12, 10], [0, 10]], thickness: 0.2, surface: wall_art}
  - {name: west, points: [[0, 10], [0, 0]], thickness: 0.2, surface: {like: wall_panels, seed: 204}}

doors:
  # The entrance (south wall runs east) and the service door to the kitchen
  # (east wall runs north). Dark on light panels, light on dark wood.
  - {name: entrance, wall: south, offset: 5.4, width: 1.2, height: 2.2, open_deg: 0, hinge: start, surface: door_dark}
  - {name: service, wall: east, offset: 7.0, width: 0.9, height: 2.1, open_deg: 0, hinge: end, surface: door_light}

boxes:
  - {name: buffet, kind: table, center: [6.0, 9.35], size: [3.0, 0.8], height: 0.9, surface: linen}
  - {name: cocktail1, kind: table, center: [4.0, 3.0], size: [0.6, 0.6], height: 1.05, surface: high_table}
  - {name: cocktail2, kind: table, center: [8.6, 6.2], size: [0.6, 0.6], height: 1.05, surface: high_table}
  - {name: side_table, kind: table, center: [11.4, 2.2], size: [0.8, 1.6], height: 0.75, surface: side_table}
  - {name: drinks, kind: counter, center: [11.45, 5.0], size: [0.7, 2.0], height: 1.0, surface: counter}
  - {name: plant_nw, kind: plant, center: [0.5, 9.5], size: [0.5, 0.5], height: 1.5, surface: leaves}
  - {name: plant_ne, kind: plant, center: [11.5, 9.5], size: [0.5, 0.5], height: 1.4, surface: {like: leaves, seed: 226}}
  - {name: plant_se, kind: plant, center: [11.5, 0.5], size: [0.5, 0.5], height: 1.3, surface: {like: leaves, seed: 227}}
  - {name: plant_sw, kind: plant, center: [0.5, 0.5], size: [0.5, 0.5], height: 1.5, surface: {like: leaves, seed: 228}}

groups:
  # Three people by the buffet's west end.
  - name: buffet_trio
    people:
      - {name: ana, position: [3.2, 7.7], height: 1.66, skin: [224, 172, 140], shirt: [160, 30, 40], trousers: [35, 35, 45]}
      - {name: ben, position: [2.767, 6.95], height: 1.82, skin: [120, 80, 55], shirt: [230, 230, 225], trousers: [50, 70, 110]}
      - {name: chen, position: [3.633, 6.95], height: 1.74, skin: [232, 190, 150], shirt: [30, 50, 100], trousers: [170, 150, 110]}
  # Four people around the first cocktail table.
  - name: table_four
    people:
      - {name: dara, position: [4.495, 3.495], height: 1.62, skin: [198, 134, 98], shirt: [40, 110, 60], trousers: [20, 20, 22]}
      - {name: emil, position: [3.505, 3.495], height: 1.86, skin: [241, 194, 167], shirt: [25, 25, 28], trousers: [25, 25, 28]}
      - {name: fatou, position: [3.505, 2.505], height: 1.70, skin: [92, 60, 40], shirt: [210, 180, 60], trousers: [40, 40, 50]}
      - {name: gus, position: [4.495, 2.505], height: 1.78, skin: [176, 120, 85], shirt: [140, 180, 220], trousers: [90, 90, 95]}
  # A pair near the north-east corner.
  - name: pair
    people:
      - {name: hana, position: [9.6, 8.1], height: 1.60, skin: [236, 188, 160], shirt: [100, 50, 120], trousers: [30, 30, 36]}
      - {name: ivan, position: [10.45, 7.7], height: 1.88, skin: [214, 160, 124], shirt: [120, 120, 125], trousers: [45, 45, 55]}
  # Five people in a circle in the south-east.
  - name: circle_five
    people:
      - {name: jo, position: [8.5, 3.95], height: 1.72, skin: [150, 100, 70], shirt: [220, 120, 40], trousers: [50, 70, 110]}
      - {name: kofi, position: [7.787, 3.432], height: 1.84, skin: [88, 56, 38], shirt: [30, 50, 100], trousers: [20, 20, 22]}
      - {name: lena, position: [8.059, 2.593], height: 1.64, skin: [240, 200, 176], shirt: [110, 30, 50], trousers: [35, 35, 45]}
      - {name: malik, position: [8.941, 2.593], height: 1.76, skin: [190, 130, 90], shirt: [230, 230, 225], trousers: [90, 90, 95]}
      - {name: nora, position: [9.213, 3.432], height: 1.68, skin: [228, 178, 146], shirt: [40, 110, 60], trousers: [170, 150, 110]}
