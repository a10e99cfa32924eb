# Bucket b0000 (format 1): the sessions its stages process. Written by `motiontrans index`; do not edit.
bucket: b0000
format: 1
sessions:
  banana_plate-c00:
    file: ../../../data/raw/sim/banana_plate-c00.mcap
    kind: calibration
  banana_plate-h0000:
    calibration: banana_plate-c00
    file: ../../../data/raw/sim/banana_plate-h0000.mcap
    kind: human
  banana_plate-h0001:
    calibration: banana_plate-c00
    file: ../../../data/raw/sim/banana_plate-h0001.mcap
    kind: human
  bread_bucket-c00:
    file: ../../../data/raw/sim/bread_bucket-c00.mcap
    kind: calibration
  bread_bucket-h0000:
    calibration: bread_bucket-c00
    file: ../../../data/raw/sim/bread_bucket-h0000.mcap
    kind: human
  bread_bucket-h0001:
    calibration: bread_bucket-c00
    file: ../../../data/raw/sim/bread_bucket-h0001.mcap
    kind: human
  bread_pad-r0000:
    file: ../../../data/raw/sim/bread_pad-r0000.mcap
    kind: robot
  bread_pad-r0001:
    file: ../../../data/raw/sim/bread_pad-r0001.mcap
    kind: robot
  bread_platform-r0000:
    file: ../../../data/raw/sim/bread_platform-r0000.mcap
    kind: robot
  bread_platform-r0001:
    file: ../../../data/raw/sim/bread_platform-r0001.mcap
    kind: robot
  capybara_ppad-r0000:
    file: ../../../data/raw/sim/capybara_ppad-r0000.mcap
    kind: robot
  capybara_ppad-r0001:
    file: ../../../data/raw/sim/capybara_ppad-r0001.mcap
    kind: robot
  close_laptop-c00:
    file: ../../../data/raw/sim/close_laptop-c00.mcap
    kind: calibration
  close_laptop-h0000:
    calibration: close_laptop-c00
    file: ../../../data/raw/sim/close_laptop-h0000.mcap
    kind: human
  close_laptop-h0001:
    calibration: close_laptop-c00
    file: ../../../data/raw/sim/close_laptop-h0001.mcap
    kind: human
  mango_bowl-r0000:
    file: ../../../data/raw/sim/mango_bowl-r0000.mcap
    kind: robot
  mango_bowl-r0001:
    file: ../../../data/raw/sim/mango_bowl-r0001.mcap
    kind: robot
  press_mouse-r0000:
    file: ../../../data/raw/sim/press_mouse-r0000.mcap
    kind: robot
  press_mouse-r0001:
    file: ../../../data/raw/sim/press_mouse-r0001.mcap
    kind: robot
  press_stapler-c00:
    file: ../../../data/raw/sim/press_stapler-c00.mcap
    kind: calibration
  press_stapler-h0000:
    calibration: press_stapler-c00
    file: ../../../data/raw/sim/press_stapler-h0000.mcap
    kind: human
  press_stapler-h0001:
    calibration: press_stapler-c00
    file: ../../../data/raw/sim/press_stapler-h0001.mcap
    kind: human
  push_cube-r0000:
    file: ../../../data/raw/sim/push_cube-r0000.mcap
    kind: robot
  push_cube-r0001:
    file: ../../../data/raw/sim/push_cube-r0001.mcap
    kind: robot
  toy_bear_box-c00:
    file: ../../../data/raw/sim/toy_bear_box-c00.mcap
    kind: calibration
  toy_bear_box-h0000:
    calibration: toy_bear_box-c00
    file: ../../../data/raw/sim/toy_bear_box-h0000.mcap
    kind: human
  toy_bear_box-h0001:
    calibration: toy_bear_box-c00
    file: ../../../data/raw/sim/toy_bear_box-h0001.mcap
    kind: human
