"""The model and settings of the compiled step, as one named tuple of arrays and scalars.

``path.build_compiled_model`` fills it from a ``Model`` and its solver settings;
``step_kernels`` reads it (numba supports named tuples in compiled code). Its own module so
that both can import it without importing each other.
"""

from collections import namedtuple

CompiledModel = namedtuple('CompiledModel', [
    'scheme', 'elements', 'master', 'dof_index', 'res_weights', 'inc_weights', 'tr_free',
    'rot_free', 'M_e', 'hub_mass', 'J_nodes', 'N', 'dN_ds', 'Gamma0', 'K0', 'C_N', 'C_M',
    'wj', 'hx', 'hth', 'elastic', 'has_loads', 'gg', 'mean_motion', 'load_node',
    'load_frame', 'load_force', 'load_moment', 'L', 'total_mass', 'floor', 'floor_m_abs',
    'floor_j_abs', 'residual_tol',
    'increment_tol', 'increment_test', 'max_iterations', 'predictor', 'tangent_reuse',
    'hub_fixed', 'hub_prescribed', 'kl', 'rigid', 'd_static', 'Q_static', 'hinge_root',
    'hinge_axis', 'hinge_offset', 'bar_start', 'bar_count', 'bar_lengths', 'dcm_first',
    'root_point', 'hub_R0', 'hub_axis', 'deploy_axis', 'elem_red', 'elem_direct',
    'closed_form', 'once_per_step', 'newmark', 'hinge_on_hub', 'bar_attach', 'bar_hinge',
    'bar_link', 'bar_base_point', 'bar_base_dcm', 'n_band'])
