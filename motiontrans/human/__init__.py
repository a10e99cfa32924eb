"""The human hand: OpenXR/MANO keypoint layouts and the stabilised wrist frame
(:mod:`motiontrans.human.keypoints`), a posable 26-joint skeleton with presets
(:mod:`motiontrans.human.hand`) and its MuJoCo avatar (:mod:`motiontrans.human.avatar`)."""
