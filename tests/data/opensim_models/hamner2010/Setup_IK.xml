<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
	<InverseKinematicsTool name="run">
		<results_directory>ResultsIK</results_directory>
		<!--Directory for input files-->
		<input_directory />
		<!--Name of the .osim file used to construct a model.-->
		<model_file>subject01_registered.osim</model_file>
		<!--A positive scalar that is used to weight the importance of satisfying constraints.
		A weighting of 'Infinity' or if it is unassigned results in the constraints being strictly 
		enforced.-->
		<constraint_weight>Inf</constraint_weight>
		<!--The accuracy of the solution in absolute terms. I.e. the number of significant
		digits to which the solution can be trusted.-->
		<accuracy>0.0001</accuracy>
		<!--Markers and coordinates to be considered (tasks) and their weightings.-->
	   <IKTaskSet name="subject03_IK">
		<objects>
			<IKMarkerTask name="Sternum">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       1.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Acromium">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.0000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Acromium">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.0000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.ASIS">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      50.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.ASIS">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      50.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="V.Sacral">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      50.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Thigh.Upper">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Thigh.Front">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Thigh.Rear">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Shank.Upper">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Shank.Front">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Shank.Rear">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Heel">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      50.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Midfoot.Sup">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Midfoot.Lat">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Toe.Lat">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Toe.Med">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Toe.Tip">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      50.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Bicep">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Elbow">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      20.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Wrist.Med">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      20.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="R.Wrist.Lat">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      20.00000000 </weight>
			</IKMarkerTask>
			
			
			<IKMarkerTask name="L.Thigh.Upper">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Thigh.Front">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Thigh.Rear">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Shank.Upper">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Shank.Front">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Shank.Rear">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Heel">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      50.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Midfoot.Sup">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Midfoot.Lat">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Toe.Lat">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Toe.Med">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>       10.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Toe.Tip">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      50.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Bicep">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> false </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      0.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Elbow">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      20.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Wrist.Med">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      20.00000000 </weight>
			</IKMarkerTask>
			<IKMarkerTask name="L.Wrist.Lat">
				<!--Whether or not this task will be used during inverse kinematics solve.-->
				<apply> true </apply>
				<!--Weight given to a marker or coordinate for solving inverse kinematics
				    problems.-->
				<weight>      20.00000000 </weight>
			</IKMarkerTask>
		</objects>
		</IKTaskSet>
	   	<!--TRC file (.trc) containing the time history of observations of marker positions.-->
		<marker_file>subject02_running.trc </marker_file>
		<!--The name of the storage (.sto or .mot) file containing coordinate observations.Coordinate values from this file are included if there is a corresponding coordinate task. -->
		<coordinate_file></coordinate_file>
		<!--Time range over which the inverse kinematics problem is solved.-->
		<time_range>0.00000000       9.983</time_range>
		<!--Flag (true or false) indicating whether or not to report marker errors from the inverse kinematics solution.-->
		<report_errors>true</report_errors>
		<!--Name of the motion file (.mot) to which the results should be written.-->
		<output_motion_file>./ResultsIK/subject02_running_ik.mot </output_motion_file>
		<!--Flag indicating whether or not to report model marker locations in ground.-->
		<report_marker_locations>true</report_marker_locations>
	</InverseKinematicsTool>
</OpenSimDocument>
	     