"""The cell graph's names a client uses, in one place: nodes, topics, services, parameters."""

# Nodes (belt_bringup.cell_graph.CELL_NODES starts them under these names).
SIM = 'sim'
CONTROLLER = 'hybrid_controller'
OPERATOR = 'simulated_operator'
RECORDER = 'recorder'
PLANNER = 'planner'
POLICY_SERVER = 'policy_server'

# Topics.
CLOCK_TOPIC = '/clock'
HELD_TOPIC = '/sim/held'                        # latched: the sim time the sim holds at
TARGET_PULLEY_TOPIC = '/sim/target_pulley'      # latched, stamped with its reset's time
BELT_STATE_TOPIC = '/sim/belt_state'
REFERENCE_TOPIC = '/experiment/reference'       # latched: the path the controller follows
CORRECTION_TOPIC = '/hybrid_controller/correction'  # only while following a reference
TOOL_POSE_TOPIC = '/hybrid_controller/tool_pose'

# Services.
SIM_RESET = '/sim/reset'                        # std_srvs/Trigger, JSON answer
SIM_EVALUATE = '/sim/evaluate'                  # std_srvs/Trigger, JSON metrics
CONTROLLER_STOP = '/hybrid_controller/stop'     # std_srvs/Trigger
RECORDER_START = '/recorder/start'              # std_srvs/Trigger
RECORDER_STOP = '/recorder/stop'                # std_srvs/Trigger, JSON report
PLANNER_PLAN = '/planner/plan'                  # nav_msgs/GetPlan
PLANNER_GENERATE = '/planner/generate'          # std_srvs/Trigger, JSON summary
POLICY_GENERATE_PATH = '/policy_server/generate_path'  # nav_msgs/GetPlan

# Parameters, by node.
SIM_SEED = 'seed'                               # -1: the nominal world
SIM_RELEASE_AT = 'schedule.release_at'
SIM_HOLD_AT = 'schedule.hold_at'
OPERATOR_ENABLED = 'enabled'
RECORDER_OUTPUT_DIR = 'output_dir'
RECORDER_PATH_ID = 'episode.path_id'
RECORDER_OPERATOR = 'episode.operator'
RECORDER_SEED = 'episode.seed'
RECORDER_OUTCOME = 'episode.outcome'
RECORDER_NOTES = 'episode.notes'
PLANNER_FORCE_LOWER = 'force.lower'
PLANNER_FORCE_UPPER = 'force.upper'


def node_of(service: str) -> str:
    """The node that serves `service` ('/sim/reset' -> 'sim')."""
    return service.strip('/').split('/')[0]
