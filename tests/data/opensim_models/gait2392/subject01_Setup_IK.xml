<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
	<InverseKinematicsTool name="subject01">
		<!--Directory used for writing results.-->
		<results_directory>./</results_directory>
		<!--Directory for input files-->
		<input_directory />
		<!--Name of the .osim file used to construct a model.-->
		<model_file>subject01_simbody.osim</model_file>
		<!--A positive scalar that is used to weight the importance of satisfying constraints.A weighting of 'Infinity' or if it is unassigned results in the constraints being strictly enforced.-->
		<constraint_weight>20</constraint_weight>
		<!--The accuracy of the solution in absolute terms. I.e. the number of significantdigits to which the solution can be trusted.-->
		<accuracy>1e-005</accuracy>
		<!--Markers and coordinates to be considered (tasks) and their weightings.-->
		<IKTaskSet name="gait2392_IK">
			<objects>
				<IKMarkerTask name="Sternum">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Acromium">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>0.5</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Acromium">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>0.5</weight>
				</IKMarkerTask>
				<IKMarkerTask name="Top.Head">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>0.1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.ASIS">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.ASIS">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="V.Sacral">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Thigh.Upper">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Thigh.Front">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Thigh.Rear">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Shank.Upper">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Shank.Front">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Shank.Rear">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Heel">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Midfoot.Sup">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Midfoot.Lat">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Toe.Lat">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Toe.Med">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.Toe.Tip">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Thigh.Upper">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Thigh.Front">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Thigh.Rear">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Shank.Upper">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Shank.Front">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Shank.Rear">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Heel">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Midfoot.Sup">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Midfoot.Lat">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Toe.Lat">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Toe.Med">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="L.Toe.Tip">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>10</weight>
				</IKMarkerTask>
				<IKCoordinateTask name="subtalar_angle_r">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1000</weight>
					<!--Indicates the source of the coordinate value for this task.  Possible values are default_value (use default value of coordinate, as specified in the model file, as the fixed target value), manual_value (use the value specified in the value property of this task as the fixed target value), or from_file (use the coordinate values from the coordinate data specified by the coordinates_file property).-->
					<value_type>default_value</value_type>
					<!--This value will be used as the desired (or prescribed) coordinate value if value_type is set to manual_value.-->
					<value>0</value>
				</IKCoordinateTask>
				<IKCoordinateTask name="mtp_angle_r">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1000</weight>
					<!--Indicates the source of the coordinate value for this task.  Possible values are default_value (use default value of coordinate, as specified in the model file, as the fixed target value), manual_value (use the value specified in the value property of this task as the fixed target value), or from_file (use the coordinate values from the coordinate data specified by the coordinates_file property).-->
					<value_type>default_value</value_type>
					<!--This value will be used as the desired (or prescribed) coordinate value if value_type is set to manual_value.-->
					<value>0</value>
				</IKCoordinateTask>
				<IKCoordinateTask name="subtalar_angle_l">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1000</weight>
					<!--Indicates the source of the coordinate value for this task.  Possible values are default_value (use default value of coordinate, as specified in the model file, as the fixed target value), manual_value (use the value specified in the value property of this task as the fixed target value), or from_file (use the coordinate values from the coordinate data specified by the coordinates_file property).-->
					<value_type>default_value</value_type>
					<!--This value will be used as the desired (or prescribed) coordinate value if value_type is set to manual_value.-->
					<value>0</value>
				</IKCoordinateTask>
				<IKCoordinateTask name="mtp_angle_l">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<!--Weight given to a marker or coordinate for solving inverse kinematics problems.-->
					<weight>1000</weight>
					<!--Indicates the source of the coordinate value for this task.  Possible values are default_value (use default value of coordinate, as specified in the model file, as the fixed target value), manual_value (use the value specified in the value property of this task as the fixed target value), or from_file (use the coordinate values from the coordinate data specified by the coordinates_file property).-->
					<value_type>default_value</value_type>
					<!--This value will be used as the desired (or prescribed) coordinate value if value_type is set to manual_value.-->
					<value>0</value>
				</IKCoordinateTask>
			</objects>
			<groups />
		</IKTaskSet>
		<!--TRC file (.trc) containing the time history of observations of marker positions.-->
		<marker_file>subject01_walk1.trc</marker_file>
		<!--The name of the storage (.sto or .mot) file containing coordinate observations.Coordinate values from this file are included if there is a corresponding coordinate task. -->
		<coordinate_file></coordinate_file>
		<!--Time range over which the inverse kinematics problem is solved.-->
		<time_range> 0.5 2.5</time_range>
		<!--Flag (true or false) indicating whether or not to report marker errors from the inverse kinematics solution.-->
		<report_errors>true</report_errors>
		<!--Name of the motion file (.mot) to which the results should be written.-->
		<output_motion_file>subject01_walk1_ik.mot</output_motion_file>
	</InverseKinematicsTool>
</OpenSimDocument>
