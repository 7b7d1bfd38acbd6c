<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="20302">
	<AnalyzeTool name="subject01">
		<defaults>
			<ControlLinear name="default">
				<is_model_control> true </is_model_control>
				<extrapolate> true </extrapolate>
				<default_min>      -1.00000000 </default_min>
				<default_max>       1.00000000 </default_max>
				<filter_on> false </filter_on>
				<use_steps> false </use_steps>
				<x_nodes/>
				<min_nodes/>
				<max_nodes/>
				<kp>     100.00000000 </kp>
				<kv>      20.00000000 </kv>
			</ControlLinear>
			<CoordinateActuator name="default">
				<isDisabled> false </isDisabled>
				<!--Minimum allowed value for control signal. Used primarily when solving
				    for control values-->
				<min_control> -infinity </min_control>
				<!--Maximum allowed value for control signal. Used primarily when solving
				    for control values-->
				<max_control> infinity </max_control>
				<coordinate>  </coordinate>
				<optimal_force>     300.00000000 </optimal_force>
			</CoordinateActuator>
			<PointActuator name="default">
				<isDisabled> false </isDisabled>
				<!--Minimum allowed value for control signal. Used primarily when solving
				    for control values-->
				<min_control> -infinity </min_control>
				<!--Maximum allowed value for control signal. Used primarily when solving
				    for control values-->
				<max_control> infinity </max_control>
				<body>  </body>
				<point>       0.00000000       0.00000000       0.00000000 </point>
				<point_is_global> false </point_is_global>
				<direction>      -1.00000000      -0.00000000      -0.00000000 </direction>
				<force_is_global> true </force_is_global>
				<optimal_force>    1000.00000000 </optimal_force>
			</PointActuator>
			<TorqueActuator name="default">
				<isDisabled> false </isDisabled>
				<!--Minimum allowed value for control signal. Used primarily when solving
				    for control values-->
				<min_control> -infinity </min_control>
				<!--Maximum allowed value for control signal. Used primarily when solving
				    for control values-->
				<max_control> infinity </max_control>
				<bodyA>  </bodyA>
				<bodyB>  </bodyB>
				<torque_is_global> true </torque_is_global>
				<axis>      -1.00000000      -0.00000000      -0.00000000 </axis>
				<optimal_force>     300.00000000 </optimal_force>
			</TorqueActuator>
			<Thelen2003Muscle name="default">
				<isDisabled> false </isDisabled>
				<!--Minimum allowed value for control signal. Used primarily when solving
				    for control values-->
				<min_control>       0.01000000 </min_control>
				<!--Maximum allowed value for control signal. Used primarily when solving
				    for control values-->
				<max_control>       1.00000000 </max_control>
				<GeometryPath name="">
					<PathPointSet name="">
						<objects/>
						<groups/>
					</PathPointSet>
					<VisibleObject name="">
						<!--Set of geometry files and associated attributes, allow .vtp, .stl,
						    .obj-->
						<GeometrySet name="">
							<objects/>
							<groups/>
						</GeometrySet>
						<!--Three scale factors for display purposes: scaleX scaleY scaleZ-->
						<scale_factors>       1.00000000       1.00000000       1.00000000 </scale_factors>
						<!--transform relative to owner specified as 3 rotations (rad) followed by
						    3 translations rX rY rZ tx ty tz-->
						<transform>      -0.00000000       0.00000000      -0.00000000       0.00000000       0.00000000       0.00000000 </transform>
						<!--Whether to show a coordinate frame-->
						<show_axes> false </show_axes>
						<!--Display Pref. 0:Hide 1:Wire 3:Flat 4:Shaded Can be overriden for
						    individual geometries-->
						<display_preference> 4 </display_preference>
					</VisibleObject>
					<PathWrapSet name="">
						<objects/>
						<groups/>
					</PathWrapSet>
				</GeometryPath>
				<optimal_force>       1.00000000 </optimal_force>
				<!--Maximum isometric force that the fibers can generate-->
				<max_isometric_force>     546.00000000 </max_isometric_force>
				<!--Optimal length of the muscle fibers-->
				<optimal_fiber_length>       0.05350000 </optimal_fiber_length>
				<!--Resting length of the tendon-->
				<tendon_slack_length>       0.07800000 </tendon_slack_length>
				<!--Angle between tendon and fibers at optimal fiber length-->
				<pennation_angle_at_optimal>       0.00000000 </pennation_angle_at_optimal>
				<!--Maximum contraction velocity of the fibers, in optimal fiberlengths
				    per second-->
				<max_contraction_velocity>      10.00000000 </max_contraction_velocity>
				<!--time constant for ramping up of muscle activation-->
				<activation_time_constant>       0.01000000 </activation_time_constant>
				<!--time constant for ramping down of muscle activation-->
				<deactivation_time_constant>       0.04000000 </deactivation_time_constant>
				<!--maximum contraction velocity at full activation in fiber lengths per
				    second-->
				<Vmax>      10.00000000 </Vmax>
				<!--maximum contraction velocity at low activation in fiber lengths per
				    second-->
				<Vmax0>       5.00000000 </Vmax0>
				<!--tendon strain due to maximum isometric muscle force-->
				<FmaxTendonStrain>       0.03300000 </FmaxTendonStrain>
				<!--passive muscle strain due to maximum isometric muscle force-->
				<FmaxMuscleStrain>       0.60000000 </FmaxMuscleStrain>
				<!--shape factor for Gaussian active muscle force-length relationship-->
				<KshapeActive>       0.50000000 </KshapeActive>
				<!--exponential shape factor for passive force-length relationship-->
				<KshapePassive>       4.00000000 </KshapePassive>
				<!--passive damping in the force-velocity relationship-->
				<damping>       0.05000000 </damping>
				<!--force-velocity shape factor-->
				<Af>       0.30000000 </Af>
				<!--maximum normalized lengthening force-->
				<Flen>       1.80000000 </Flen>
			</Thelen2003Muscle>
			<Schutte1993Muscle name="default">
				<isDisabled> false </isDisabled>
				<!--Minimum allowed value for control signal. Used primarily when solving
				    for control values-->
				<min_control>       0.01000000 </min_control>
				<!--Maximum allowed value for control signal. Used primarily when solving
				    for control values-->
				<max_control>       1.00000000 </max_control>
				<GeometryPath name="">
					<PathPointSet name="">
						<objects/>
						<groups/>
					</PathPointSet>
					<VisibleObject name="">
						<!--Set of geometry files and associated attributes, allow .vtp, .stl,
						    .obj-->
						<GeometrySet name="">
							<objects/>
							<groups/>
						</GeometrySet>
						<!--Three scale factors for display purposes: scaleX scaleY scaleZ-->
						<scale_factors>       1.00000000       1.00000000       1.00000000 </scale_factors>
						<!--transform relative to owner specified as 3 rotations (rad) followed by
						    3 translations rX rY rZ tx ty tz-->
						<transform>      -0.00000000       0.00000000      -0.00000000       0.00000000       0.00000000       0.00000000 </transform>
						<!--Whether to show a coordinate frame-->
						<show_axes> false </show_axes>
						<!--Display Pref. 0:Hide 1:Wire 3:Flat 4:Shaded Can be overriden for
						    individual geometries-->
						<display_preference> 4 </display_preference>
					</VisibleObject>
					<PathWrapSet name="">
						<objects/>
						<groups/>
					</PathWrapSet>
				</GeometryPath>
				<optimal_force>       1.00000000 </optimal_force>
				<!--Maximum isometric force that the fibers can generate-->
				<max_isometric_force>     546.00000000 </max_isometric_force>
				<!--Optimal length of the muscle fibers-->
				<optimal_fiber_length>       0.05350000 </optimal_fiber_length>
				<!--Resting length of the tendon-->
				<tendon_slack_length>       0.07800000 </tendon_slack_length>
				<!--Angle between tendon and fibers at optimal fiber length-->
				<pennation_angle_at_optimal>       0.00000000 </pennation_angle_at_optimal>
				<!--Maximum contraction velocity of the fibers, in optimal fiberlengths
				    per second-->
				<max_contraction_velocity>      10.00000000 </max_contraction_velocity>
				<!--Scale factor for normalizing time-->
				<time_scale>       0.10000000 </time_scale>
				<!--Parameter used in time constant of ramping up of muscle force-->
				<activation1>       0.00000000 </activation1>
				<!--Parameter used in time constant of ramping up and ramping down of
				    muscle force-->
				<activation2>       0.00000000 </activation2>
				<!--Damping factor related to maximum contraction velocity-->
				<damping>       0.05000000 </damping>
				<!--Function representing force-length behavior of tendon-->
				<tendon_force_length_curve>
					<NaturalCubicSpline name="">
						<x>     -10.00000000      -0.00200000      -0.00100000       0.00000000       0.00131000       0.00281000       0.00431000       0.00581000       0.00731000       0.00881000       0.01030000       0.01180000       0.01230000       9.20000000       9.20100000       9.20200000      20.00000000 </x>
						<y>       0.00000000       0.00000000       0.00000000       0.00000000       0.01080000       0.02570000       0.04350000       0.06520000       0.09150000       0.12300000       0.16100000       0.20800000       0.22700000     345.00000000     345.00000000     345.00000000     345.00000000 </y>
					</NaturalCubicSpline>
				</tendon_force_length_curve>
				<!--Function representing active force-length behavior of muscle fibers-->
				<active_force_length_curve>
					<NaturalCubicSpline name="">
						<x>      -5.30769200      -4.30769200      -1.92307700      -0.88461500      -0.26923100       0.23076900       0.46153800       0.52725000       0.62875000       0.71875000       0.86125000       1.04500000       1.21750000       1.43875000       1.50000000       1.61538500       2.00000000       2.96153800       3.69230800       5.46153800       9.90190200 </x>
						<y>       0.01218800       0.02189900       0.03646600       0.05249300       0.07531200       0.11415800       0.15785900       0.22666700       0.63666700       0.85666700       0.95000000       0.99333300       0.77000000       0.24666700       0.19382100       0.13325200       0.07268300       0.04441700       0.03634100       0.02189900       0.00733200 </y>
					</NaturalCubicSpline>
				</active_force_length_curve>
				<!--Function representing passive force-length behavior of muscle fibers-->
				<passive_force_length_curve>
					<NaturalCubicSpline name="">
						<x>      -5.00000000       0.99800000       0.99900000       1.00000000       1.10000000       1.20000000       1.30000000       1.40000000       1.50000000       1.60000000       1.60100000       1.60200000       5.00000000 </x>
						<y>       0.00000000       0.00000000       0.00000000       0.00000000       0.03500000       0.12000000       0.26000000       0.55000000       1.17000000       2.00000000       2.00000000       2.00000000       2.00000000 </y>
					</NaturalCubicSpline>
				</passive_force_length_curve>
			</Schutte1993Muscle>
			<CMC_Joint name="default">
				<!--Flag (true or false) indicating whether or not a task is on.-->
				<on> false </on>
				<!--Weight with which a task is tracked relative to other tasks. To track
				    a task more tightly, make the weight larger.-->
				<weight>       1.00000000       1.00000000       1.00000000 </weight>
				<!--Name of body frame with respect to which a tracking objective is
				    specified. The special name 'center_of_mass' refers to the system
				    center of mass. This property is not used for tracking joint angles.-->
				<wrt_body> -1 </wrt_body>
				<!--Name of body frame in which the tracking objectives are expressed.
				    This property is not used for tracking joint angles.-->
				<express_body> -1 </express_body>
				<!--Array of 3 flags (each true or false) specifying whether a component
				    of a task is active.  For example, tracking the trajectory of a point
				    in space could have three components (x,y,z).  This allows each of
				    those to be made active (true) or inactive (false).  A task for
				    tracking a joint coordinate only has one component.-->
				<active> false false false </active>
				<!--Position error feedback gain (stiffness). To achieve critical damping
				    of errors, choose kv = 2*sqrt(kp).-->
				<kp>       1.00000000       1.00000000       1.00000000 </kp>
				<!--Velocity error feedback gain (damping). To achieve critical damping of
				    errors, choose kv = 2*sqrt(kp).-->
				<kv>       1.00000000       1.00000000       1.00000000 </kv>
				<!--Feedforward acceleration gain.  This is normally set to 1.0, so no
				    gain.-->
				<ka>       1.00000000       1.00000000       1.00000000 </ka>
				<!--Direction vector[3] for component 0 of a task. Joint tasks do not use
				    this propery.-->
				<r0>       0.00000000       0.00000000       0.00000000 </r0>
				<!--Direction vector[3] for component 1 of a task. Joint tasks do not use
				    this property.-->
				<r1>       0.00000000       0.00000000       0.00000000 </r1>
				<!--Direction vector[3] for component 2 of a task. Joint tasks do not use
				    this property.-->
				<r2>       0.00000000       0.00000000       0.00000000 </r2>
				<!--Name of the coordinate to be tracked.-->
				<coordinate>  </coordinate>
				<!--Error limit on the tracking accuracy for this coordinate. If the
				    tracking errors approach this limit, the weighting for this coordinate
				    is increased.-->
				<limit>       0.00000000 </limit>
			</CMC_Joint>
		</defaults>
		<!--Name of the .osim file used to construct a model.-->
		<model_file> subject01_simbody_adjusted.osim </model_file>
		<!--Replace the model's force set with sets specified in
		    <force_set_files>? If false, the force set is appended to.-->
		<replace_force_set> false </replace_force_set>
		<!--List of xml files used to construct an force set for the model.-->
		<force_set_files> gait2392_SO_weak_Residual_Actuators.xml </force_set_files>
		<!--Directory used for writing results.-->
		<results_directory> ResultsStaticOptimization </results_directory>
		<!--Output precision.  It is 20 by default.-->
		<output_precision> 20 </output_precision>
		<!--Initial time for the simulation.-->
		<initial_time>       0.50000000 </initial_time>
		<!--Final time for the simulation.-->
		<final_time>       2.00000000 </final_time>
		<!--Flag indicating whether or not to compute equilibrium values for
		    states other than the coordinates or speeds.  For example, equilibrium
		    muscle fiber lengths or muscle forces.-->
		<solve_for_equilibrium_for_auxiliary_states> false </solve_for_equilibrium_for_auxiliary_states>
		<!--Maximum number of integrator steps.-->
		<maximum_number_of_integrator_steps> 20000 </maximum_number_of_integrator_steps>
		<!--Maximum integration step size.-->
		<maximum_integrator_step_size>       1.00000000 </maximum_integrator_step_size>
		<!--Minimum integration step size.-->
		<minimum_integrator_step_size>       0.00000001 </minimum_integrator_step_size>
		<!--Integrator error tolerance. When the error is greater, the integrator
		    step size is decreased.-->
		<integrator_error_tolerance>       0.00100000 </integrator_error_tolerance>
		<!--Set of analyses to be run during the investigation.-->
		<AnalysisSet name="Analyses">
			<objects>
				<StaticOptimization name="StaticOptimization">
					<!--Flag (true or false) specifying whether whether on. True by default.-->
					<on> true </on>
					<!--Start time.-->
					<start_time>       0.50000000 </start_time>
					<!--End time.-->
					<end_time>       2.00000000 </end_time>
					<!--Specifies how often to store results during a simulation. More
					    specifically, the interval (a positive integer) specifies how many
					    successful integration steps should be taken before results are
					    recorded again.-->
					<step_interval> 10 </step_interval>
					<!--Flag (true or false) indicating whether the results are in degrees or
					    not.-->
					<in_degrees> true </in_degrees>
					<!--If true, the model's own force set will be used in the static
					    optimization computation.  Otherwise, inverse dynamics for coordinate
					    actuators will be computed for all unconstrained degrees of freedom.-->
					<use_model_force_set> true </use_model_force_set>
					<!--A double indicating the exponent to raise activations to when solving
					    static optimization.-->
					<activation_exponent>       2.00000000 </activation_exponent>
					<!--If true muscle force-length curve is observed while running
					    optimization.-->
					<use_muscle_physiology> true </use_muscle_physiology>
				</StaticOptimization>
			</objects>
			<groups/>
		</AnalysisSet>
		<!--Controller objects in the model.-->
		<ControllerSet name="Controllers">
			<objects/>
			<groups/>
		</ControllerSet>
		<!--XML file (.xml) containing the external loads applied to the model as
		    a set of PrescribedForce(s).-->
		<external_loads_file> foot_floor_loads.xml </external_loads_file>
		<!--Storage file (.sto) containing the time history of states for the
		    model. This file often contains multiple rows of data, each row being
		    a time-stamped array of states. The first column contains the time.
		    The rest of the columns contain the states in the order appropriate
		    for the model. In a storage file, unlike a motion file (.mot),
		    non-uniform time spacing is allowed.  If the user-specified initial
		    time for a simulation does not correspond exactly to one of the time
		    stamps in this file, inerpolation is NOT used because it is sometimes
		    necessary to an exact set of states for analyses.  Instead, the
		    closest earlier set of states is used.-->
		<states_file>  </states_file>
		<!--Motion file (.mot) or storage file (.sto) containing the time history
		    of the generalized coordinates for the model. These can be specified
		    in place of the states file.-->
		<coordinates_file> subject01_walk1_RRA_Kinematics_q.sto </coordinates_file>
		<!--Storage file (.sto) containing the time history of the generalized
		    speeds for the model. If coordinates_file is used in place of
		    states_file, these can be optionally set as well to give the speeds.
		    If not specified, speeds will be computed from coordinates by
		    differentiation.-->
		<speeds_file>  </speeds_file>
		<!--Low-pass cut-off frequency for filtering the coordinates_file data
		    (currently does not apply to states_file or speeds_file). A negative
		    value results in no filtering. The default value is -1.0, so no
		    filtering.-->
		<lowpass_cutoff_frequency_for_coordinates>      -1.00000000 </lowpass_cutoff_frequency_for_coordinates>
	</AnalyzeTool>
</OpenSimDocument>

