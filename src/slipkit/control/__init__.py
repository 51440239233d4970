"""Controllers, detectors and estimators. Pure numpy: no MuJoCo, no torch.

Everything here sees only what a real robot senses (taxels, dynamic channels, gripper
position, arm pose), so a hardware backend can run it unchanged.
"""
