# TD3 with prioritized replay (paper Appendix A.2 table where it gives a value).
actor_hidden: [100, 100]
critic_hidden: [500, 500]
lr: 1.0e-3
lr_critic: ${algo.lr}
batch_size: 64
gamma: 0.99
tau: 0.005
policy_noise: 0.2
noise_clip: 0.5
policy_delay: 2
noise: gaussian            # gaussian | ou
sigma_init: 0.5
sigma_end: 0.3
sigma_anneal_steps: 100000
replay_size: 300000
prioritized: true
alpha: 0.6
beta: 0.4                  # PER importance-sampling exponent; fixed unless beta_end is set
beta_end: null             # e.g. 1.0: anneal beta linearly to it (Schaul et al. 2016)
beta_anneal_steps: 100000  # env steps from the first RL step over which beta reaches beta_end
n_step: 1
utd: 1                     # gradient updates per update round
update_every: 1            # env steps per update round (update-to-data ratio = utd / update_every)
bc_weight: 0.0             # behaviour-cloning term towards demonstration actions
actor_l2: 0.0              # mean(a^2) penalty in the actor loss
normalize_q: false         # actor loss -Q / mean|Q|
q_weight_ramp: 0           # env steps over which the actor's -Q term ramps in from 0 (0: off)
matmul_precision: ieee     # ieee (fp32) | bf16: bfloat16 inputs to the update's matrix products
                           # (fp32 accumulation; opt-in, rmpl/loss.py; ~20% faster updates on CPU)
