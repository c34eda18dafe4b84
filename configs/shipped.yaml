# The recipe of the embedded checkpoint (coopdiff_core/checkpoints/coopdiff_cpu.safetensors).
# From the repository root, after `bash research/real_data.sh convert` (the real bags into out/real/bags):
#     coopdiff-train --recipe configs/shipped.yaml
# then copy runs/shipped/model.safetensors over the embedded checkpoint. About 15 minutes on 2 CPU cores.
# Chosen on the cross-group validation split (docs/results.md); the weights inherit the training data's
# licences, most of them non-commercial research (docs/model_card.md).
bags:
  - {path: out/real/bags/OMOMO, weight: 1}              # OMOMO in the InterAct format: subject sub2
  - {path: out/real/bags/BallPlay-M, weight: 1}         # SkillMimic BallPlay-M: one basketball player
  - {path: out/real/bags/ParaHome, weight: 0.1}         # SkillMimic's ParaHome clips (kettle, pan)
  - {path: out/real/bags/ParaHome-InterAct, weight: 1}  # ParaHome in the InterAct dict form: its train scenes
  - {path: bags/synthetic/train, weight: 0.7}           # the bundled synthetic interactions
variant: coopdiff
size: cpu
model_config:
  loss: {contact: 0.25, object: 2.0}   # the contacts' weight in the body loss, the object loss's weight
  body_prior: true            # the body: a ridge on the history's joint steps (fitted at the start) + the network
  body_prior_features: steps
  rotation_prior: true        # the object's rotation and translation: constant velocity's + the network
  translation_prior: true
steps: [1500, 500, 500]       # the three stages (coopdiff_core/train.py)
batch_size: 32
lr: 3.0e-4
seed: 0
threads: 1
out: runs/shipped
