# The learner's progress (asv_learner.learner_node), on learner_status: reliable and latched
# (transient local), published at every phase change and after every finished episode. Each
# message is the whole status (not a difference): a late subscriber needs only the last one.

std_msgs/Header header

# starting, waiting (for its workers), collecting (an update's batch), evaluating (the
# exploration-free evaluation episodes), updating (computing the step), done, error, stopped
string phase
# The update in progress (0: the evaluation of theta_0; in done: the last update made) and
# the updates of the run (0: not known yet)
uint32 update
uint32 updates
# collecting / evaluating: episodes finished in this update so far, of the episodes it runs
# when no step needs shortening (0: not known)
uint32 episode
uint32 episodes_of
# The namespace of the worker that ran the last finished episode ("/" the single stack;
# "" none yet)
string worker
# collecting / evaluating: the costs J of this update's finished episodes, in order
float64[] episode_costs
# done: the batch mean J of every update (NaN where unknown), the exploration-free J on the
# evaluation seeds of theta_0 and after every update (NaN where unknown), the final policy's J
# (NaN: no final episode)
float64[] update_j
float64[] evaluation_j
float64 final_j
# The workers episodes may go to now; the lost ones, with (same order) the reason and the
# update each was lost in
string[] workers
string[] lost_workers
string[] lost_reasons
uint32[] lost_in_update
# error: the reason the learning stopped
string error
# The learner's join of states and policy outputs so far: steps missing, repeated, out of
# order and arrived after their episode was closed
uint64 gaps
uint64 duplicates
uint64 out_of_order
uint64 late
