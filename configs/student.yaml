# The recipe of the distilled student: the embedded checkpoint's DDIM-5 sampler (the teacher) distilled into
# one DDIM step (coopdiff_core/distill.py). From the repository root, after `bash research/real_data.sh convert`:
#     coopdiff-distill --recipe configs/student.yaml
# The same bags and weights as the teacher's recipe (configs/shipped.yaml).
bags:
  - {path: out/real/bags/OMOMO, weight: 1}
  - {path: out/real/bags/BallPlay-M, weight: 1}
  - {path: out/real/bags/ParaHome, weight: 0.1}
  - {path: out/real/bags/ParaHome-InterAct, weight: 1}
  - {path: bags/synthetic/train, weight: 0.7}
teacher: teacher                # coopdiff_core/checkpoints/coopdiff_cpu_teacher.safetensors
student_steps: 1
teacher_steps: 5
steps: 1500
batch_size: 16
num_samples: 2
lr: 1.0e-4
seed: 0
threads: 1
snapshot_every: 250
out: runs/student
